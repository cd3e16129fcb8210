#include "record/mcap_writer.hpp"

#include <array>
#include <cerrno>
#include <cstring>

#include "lwrctl/sim/runner.hpp"

namespace lwrctl::sim {

namespace {

// Record opcodes (spec, "Records").
enum Op : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kStatistics = 0x0B,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};

constexpr std::array<std::uint8_t, 8> kMagic = {0x89, 'M', 'C', 'A', 'P', 0x30, '\r', '\n'};

// Little-endian fixed-width integers and the spec's length-prefixed types ("Serialization").
template <class T>
void put_le(std::string& s, T v) {
  for (std::size_t i = 0; i < sizeof(T); ++i)
    s += static_cast<char>(static_cast<std::uint8_t>(static_cast<std::uint64_t>(v) >> (8 * i)));
}
void put_u8(std::string& s, std::uint8_t v) { s += static_cast<char>(v); }
void put_u16(std::string& s, std::uint16_t v) { put_le(s, v); }
void put_u32(std::string& s, std::uint32_t v) { put_le(s, v); }
void put_u64(std::string& s, std::uint64_t v) { put_le(s, v); }
void put_string(std::string& s, std::string_view v) {
  put_u32(s, static_cast<std::uint32_t>(v.size()));
  s.append(v);
}
// <opcode><uint64 content length><content>
std::string record(Op op, const std::string& content) {
  std::string r;
  r.reserve(9 + content.size());
  put_u8(r, op);
  put_u64(r, content.size());
  r += content;
  return r;
}

std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) c = (c & 1u) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    t[i] = c;
  }
  return t;
}

std::uint32_t crc_of(const std::string& s) {
  return crc32_update(0, reinterpret_cast<const std::uint8_t*>(s.data()), s.size());
}

}  // namespace

std::uint32_t crc32_update(std::uint32_t crc, const std::uint8_t* data, std::size_t n) {
  static const std::array<std::uint32_t, 256> table = make_crc_table();
  std::uint32_t c = crc ^ 0xFFFFFFFFu;
  for (std::size_t i = 0; i < n; ++i) c = table[(c ^ data[i]) & 0xFFu] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

McapWriter::McapWriter(std::filesystem::path file, std::size_t chunk_bytes)
    : file_(std::move(file)), chunk_bytes_(chunk_bytes) {
  errno = 0;
  out_.open(file_, std::ios::binary | std::ios::trunc);
  if (!out_)
    throw OutputError("cannot write " + file_.string() +
                      (errno ? std::string(": ") + std::strerror(errno) : ""));
  emit(std::string(kMagic.begin(), kMagic.end()));
  std::string h;
  put_string(h, "");  // profile: none of the well-known ones (not ROS)
  put_string(h, "lwrctl");
  emit(record(kHeader, h));
}

void McapWriter::emit(const std::string& bytes) {
  out_.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out_) throw OutputError("cannot write " + file_.string());
  data_crc_ =
      crc32_update(data_crc_, reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
  pos_ += bytes.size();
}

std::string McapWriter::schema_record(const SchemaRec& s) {
  std::string c;
  put_u16(c, s.id);
  put_string(c, s.name);
  put_string(c, "jsonschema");
  put_string(c, s.data);  // uint32 length-prefixed bytes
  return record(kSchema, c);
}

std::string McapWriter::channel_record(const ChannelRec& ch) {
  std::string c;
  put_u16(c, ch.id);
  put_u16(c, ch.schema_id);
  put_string(c, ch.topic);
  put_string(c, "json");
  put_u32(c, 0);  // metadata: an empty Map<string, string>
  return record(kChannel, c);
}

std::uint16_t McapWriter::add_schema(const std::string& name, const std::string& json_schema) {
  const auto id = static_cast<std::uint16_t>(schemas_.size() + 1);
  schemas_.push_back({id, name, json_schema});
  // Before any message of a channel that refers to it: in the open chunk, or the data section.
  if (chunk_.empty())
    emit(schema_record(schemas_.back()));
  else
    chunk_ += schema_record(schemas_.back());
  return id;
}

std::uint16_t McapWriter::add_channel(const std::string& topic, std::uint16_t schema_id) {
  const auto id = static_cast<std::uint16_t>(channels_.size() + 1);
  channels_.push_back({id, schema_id, topic});
  if (chunk_.empty())
    emit(channel_record(channels_.back()));
  else
    chunk_ += channel_record(channels_.back());
  return id;
}

void McapWriter::write_message(std::uint16_t channel, std::uint64_t log_time_ns,
                               std::string_view data) {
  std::string c;
  c.reserve(22 + data.size());
  put_u16(c, channel);
  put_u32(c, sequence_[channel]++);
  put_u64(c, log_time_ns);
  put_u64(c, log_time_ns);  // publish_time: not available, so the log time (spec)
  c.append(data);
  chunk_msgs_[channel].emplace_back(log_time_ns, chunk_.size());  // offset in the chunk's records
  chunk_ += record(kMessage, c);
  if (!chunk_has_msgs_ || log_time_ns < chunk_start_) chunk_start_ = log_time_ns;
  if (!chunk_has_msgs_ || log_time_ns > chunk_end_) chunk_end_ = log_time_ns;
  chunk_has_msgs_ = true;
  if (message_count_ == 0 || log_time_ns < first_time_) first_time_ = log_time_ns;
  if (message_count_ == 0 || log_time_ns > last_time_) last_time_ = log_time_ns;
  ++message_count_;
  ++per_channel_[channel];
  if (chunk_.size() >= chunk_bytes_) close_chunk();
}

void McapWriter::close_chunk() {
  if (chunk_.empty()) return;
  ChunkIndexRec ix{};
  ix.start_time = chunk_has_msgs_ ? chunk_start_ : 0;
  ix.end_time = chunk_has_msgs_ ? chunk_end_ : 0;
  ix.size = chunk_.size();
  std::string c;
  put_u64(c, ix.start_time);
  put_u64(c, ix.end_time);
  put_u64(c, chunk_.size());  // uncompressed_size
  put_u32(c, crc_of(chunk_));
  put_string(c, "");  // compression: none
  put_u64(c, chunk_.size());
  c += chunk_;
  const std::string rec = record(kChunk, c);
  ix.offset = pos_;
  ix.length = rec.size();
  emit(rec);
  const std::uint64_t index_start = pos_;
  for (const auto& [channel, entries] : chunk_msgs_) {
    std::string m;
    put_u16(m, channel);
    put_u32(m, static_cast<std::uint32_t>(entries.size() * 16));  // Array<Tuple<Timestamp, uint64>>
    for (const auto& [time, offset] : entries) {
      put_u64(m, time);
      put_u64(m, offset);
    }
    ix.index_offsets[channel] = pos_;
    emit(record(kMessageIndex, m));
  }
  ix.index_length = pos_ - index_start;
  chunk_index_.push_back(ix);
  chunk_.clear();
  chunk_msgs_.clear();
  chunk_has_msgs_ = false;
}

void McapWriter::finish() {
  if (finished_) return;
  close_chunk();
  {
    std::string c;
    put_u32(c, data_crc_);  // of all bytes from the start of the file up to Data End
    emit(record(kDataEnd, c));
  }
  // Summary section: groups of one opcode each, located by the Summary Offset records.
  const std::uint64_t summary_start = pos_;
  std::string summary;
  struct Group {
    Op op;
    std::uint64_t start, length;
  };
  std::vector<Group> groups;
  auto group = [&](Op op, const std::string& bytes) {
    if (bytes.empty()) return;
    groups.push_back({op, summary_start + summary.size(), bytes.size()});
    summary += bytes;
  };
  std::string g;
  for (const SchemaRec& s : schemas_) g += schema_record(s);
  group(kSchema, g);
  g.clear();
  for (const ChannelRec& ch : channels_) g += channel_record(ch);
  group(kChannel, g);
  {
    std::string c;
    put_u64(c, message_count_);
    put_u16(c, static_cast<std::uint16_t>(schemas_.size()));
    put_u32(c, static_cast<std::uint32_t>(channels_.size()));
    put_u32(c, 0);  // attachments
    put_u32(c, 0);  // metadata
    put_u32(c, static_cast<std::uint32_t>(chunk_index_.size()));
    put_u64(c, message_count_ ? first_time_ : 0);
    put_u64(c, message_count_ ? last_time_ : 0);
    put_u32(c, static_cast<std::uint32_t>(per_channel_.size() * 10));  // Map<uint16, uint64>
    for (const auto& [id, n] : per_channel_) {
      put_u16(c, id);
      put_u64(c, n);
    }
    group(kStatistics, record(kStatistics, c));
  }
  g.clear();
  for (const ChunkIndexRec& ix : chunk_index_) {
    std::string c;
    put_u64(c, ix.start_time);
    put_u64(c, ix.end_time);
    put_u64(c, ix.offset);
    put_u64(c, ix.length);
    put_u32(c, static_cast<std::uint32_t>(ix.index_offsets.size() * 10));
    for (const auto& [id, off] : ix.index_offsets) {
      put_u16(c, id);
      put_u64(c, off);
    }
    put_u64(c, ix.index_length);
    put_string(c, "");
    put_u64(c, ix.size);  // compressed_size (no compression)
    put_u64(c, ix.size);
    g += record(kChunkIndex, c);
  }
  group(kChunkIndex, g);
  const std::uint64_t summary_offset_start = summary_start + summary.size();
  for (const Group& gr : groups) {
    std::string c;
    put_u8(c, gr.op);
    put_u64(c, gr.start);
    put_u64(c, gr.length);
    summary += record(kSummaryOffset, c);
  }
  // Footer: the summary CRC covers the summary sections and the footer up to summary_crc.
  std::string footer;
  put_u8(footer, kFooter);
  put_u64(footer, 8 + 8 + 4);
  put_u64(footer, summary_start);
  put_u64(footer, summary_offset_start);
  const std::string crc_part = summary + footer;
  put_u32(footer, crc_of(crc_part));
  emit(summary + footer + std::string(kMagic.begin(), kMagic.end()));
  out_.flush();
  out_.close();
  if (out_.fail()) throw OutputError("cannot write " + file_.string());
  finished_ = true;
}

}  // namespace lwrctl::sim
