#pragma once
// An MCAP writer (issue 22) written from the published specification (mcap.dev/spec,
// major version 0): magic, Header, the data section of Schema and Channel records and
// uncompressed Chunks each followed by its Message Index records, Data End, then the
// summary section (Schema, Channel, Statistics, Chunk Index records), the Summary
// Offset section and the Footer. CRC32s of chunks, data and summary are filled in.
// Messages must come in non-decreasing log time per chunk order (one run: they do).
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace lwrctl::sim {

// The CRC-32 of zlib / ISO-HDLC (reflected polynomial 0xEDB88320), as MCAP uses.
std::uint32_t crc32_update(std::uint32_t crc, const std::uint8_t* data, std::size_t n);

class McapWriter {
 public:
  // Opens `file` and writes the magic and the Header (profile "", library "lwrctl").
  // chunk_bytes: a chunk is closed when its records reach this size.
  explicit McapWriter(std::filesystem::path file, std::size_t chunk_bytes = 1u << 20);
  // A JSON-Schema schema (encoding "jsonschema"); returns its id (1, 2, ...).
  std::uint16_t add_schema(const std::string& name, const std::string& json_schema);
  // A channel with message encoding "json"; returns its id (1, 2, ...).
  std::uint16_t add_channel(const std::string& topic, std::uint16_t schema_id);
  void write_message(std::uint16_t channel, std::uint64_t log_time_ns, std::string_view data);
  // The last chunk, Data End, summary, Footer, magic; throws OutputError on a failed write.
  void finish();
  [[nodiscard]] std::uint64_t message_count() const { return message_count_; }

 private:
  struct SchemaRec {
    std::uint16_t id;
    std::string name, data;
  };
  struct ChannelRec {
    std::uint16_t id, schema_id;
    std::string topic;
  };
  struct ChunkIndexRec {
    std::uint64_t start_time, end_time, offset, length, index_length, size;
    std::map<std::uint16_t, std::uint64_t> index_offsets;
  };
  void emit(const std::string& bytes);  // to the file, updating the data CRC
  void close_chunk();
  static std::string schema_record(const SchemaRec&);
  static std::string channel_record(const ChannelRec&);

  std::filesystem::path file_;
  std::ofstream out_;
  std::size_t chunk_bytes_;
  std::uint64_t pos_ = 0;
  std::uint32_t data_crc_ = 0;
  bool finished_ = false;
  std::vector<SchemaRec> schemas_;
  std::vector<ChannelRec> channels_;
  std::vector<ChunkIndexRec> chunk_index_;
  // The open chunk: its records, message index entries per channel, time range.
  std::string chunk_;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_msgs_;
  std::uint64_t chunk_start_ = 0, chunk_end_ = 0;
  bool chunk_has_msgs_ = false;
  // Statistics.
  std::uint64_t message_count_ = 0, first_time_ = 0, last_time_ = 0;
  std::map<std::uint16_t, std::uint64_t> per_channel_;
  std::map<std::uint16_t, std::uint32_t> sequence_;
};

}  // namespace lwrctl::sim
