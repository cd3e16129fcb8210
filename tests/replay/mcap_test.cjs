// Reads a run's run.mcap back with @mcap/core (issue 22), an implementation independent
// of the project's writer (sim_host/src/record/mcap_writer.cpp):
//  - the stream reader parses every record with CRC validation (chunks, data section,
//    summary) up to the trailing magic;
//  - the indexed reader finds the summary: statistics, 7 channels with JSON schemas,
//    chunk indexes whose message indexes locate every message;
//  - message content: the first /joint_states message holds q of timeseries.csv's first
//    row, /tf carries the 8 DH frames, /collision_events the first mode.
//   node mcap_test.cjs RUN_DIR       exit 0 pass, 1 fail, 77 skipped (no @mcap/core)
'use strict';
const fs = require('fs');
const path = require('path');

let mcap;
try {
  mcap = require('@mcap/core');
} catch (e) {
  console.log('SKIPPED: @mcap/core not installed (scripts/deps test runs npm ci in sim_host/replay): ' + e.message);
  process.exit(77);
}
const dir = process.argv[2];
const file = path.join(dir, 'run.mcap');
const bytes = new Uint8Array(fs.readFileSync(file));
let failed = false;
const fail = (m) => { console.error('FAIL: ' + m); failed = true; };
const expect = (c, m) => { if (!c) fail(m); };
const EXPECTED = ['/joint_states', '/tf', '/forces', '/residual', '/task_errors', '/mode', '/collision_events'];

(async () => {
  // 1. Every record, CRCs validated.
  const stream = new mcap.McapStreamReader({ validateCrcs: true });
  stream.append(bytes);
  const counts = {};
  let streamMessages = 0;
  for (let r; (r = stream.nextRecord());) {
    counts[r.type] = (counts[r.type] || 0) + 1;
    if (r.type === 'Message') ++streamMessages;
  }
  expect(stream.done(), 'the stream reader did not reach the end of the file');
  expect(stream.bytesRemaining() === 0, `${stream.bytesRemaining()} bytes left unparsed`);
  console.log('records:', JSON.stringify(counts));
  for (const t of ['Header', 'Schema', 'Channel', 'Message', 'DataEnd', 'Statistics', 'ChunkIndex', 'SummaryOffset', 'Footer'])
    expect(counts[t] > 0, `no ${t} record`);

  // 2. The summary through the index.
  const readable = {
    size: async () => BigInt(bytes.length),
    read: async (offset, length) => bytes.subarray(Number(offset), Number(offset + length)),
  };
  const reader = await mcap.McapIndexedReader.Initialize({ readable });
  const st = reader.statistics;
  expect(st !== undefined, 'no statistics in the summary');
  console.log(`statistics: ${st.messageCount} messages, ${st.channelCount} channels, ${st.schemaCount} schemas, ${st.chunkCount} chunks`);
  expect(st.messageCount === BigInt(streamMessages), `statistics say ${st.messageCount} messages, the stream has ${streamMessages}`);
  expect(st.channelCount === EXPECTED.length, `channel count ${st.channelCount}, expected ${EXPECTED.length}`);
  expect(reader.channelsById.size === EXPECTED.length, `summary has ${reader.channelsById.size} channels`);
  expect(st.chunkCount === reader.chunkIndexes.length && st.chunkCount > 0, 'chunk count / chunk indexes');
  const topics = [...reader.channelsById.values()].map((c) => c.topic);
  for (const t of EXPECTED) expect(topics.includes(t), `no channel ${t}`);
  for (const ch of reader.channelsById.values()) {
    expect(ch.messageEncoding === 'json', `${ch.topic}: encoding ${ch.messageEncoding}`);
    const sc = reader.schemasById.get(ch.schemaId);
    expect(sc && sc.encoding === 'jsonschema', `${ch.topic}: no JSON schema`);
    if (sc) JSON.parse(new TextDecoder().decode(sc.data));  // the schema is JSON
    const n = st.channelMessageCounts.get(ch.id);
    expect(n > 0n, `${ch.topic}: no messages in the statistics`);
  }

  // 3. Messages through the index: all of them, in time order, and their content.
  const dec = new TextDecoder();
  let indexed = 0, last = -1n, firstJoint, firstTf, firstEvent, taskErr;
  const byTopic = new Map([...reader.channelsById.values()].map((c) => [c.id, c.topic]));
  for await (const m of reader.readMessages({ validateCrcs: true })) {
    ++indexed;
    expect(m.logTime >= last, 'messages out of time order');
    last = m.logTime;
    const topic = byTopic.get(m.channelId);
    if (topic === '/joint_states' && !firstJoint) firstJoint = JSON.parse(dec.decode(m.data));
    if (topic === '/tf' && !firstTf) firstTf = JSON.parse(dec.decode(m.data));
    if (topic === '/collision_events' && !firstEvent) firstEvent = JSON.parse(dec.decode(m.data));
    if (topic === '/task_errors' && !taskErr) taskErr = JSON.parse(dec.decode(m.data));
  }
  expect(BigInt(indexed) === st.messageCount, `the index located ${indexed} of ${st.messageCount} messages`);
  const csv = fs.readFileSync(path.join(dir, 'timeseries.csv'), 'utf8').split('\n');
  const head = csv[0].split(','), row = csv[1].split(',').map(Number);
  const q0 = [1, 2, 3, 4, 5, 6, 7].map((j) => row[head.indexOf('q' + j)]);
  expect(firstJoint && firstJoint.position.length === 7, '/joint_states: no 7 positions');
  if (firstJoint) {
    for (let j = 0; j < 7; ++j)
      expect(Math.abs(firstJoint.position[j] - q0[j]) <= 1e-6 * Math.max(1, Math.abs(q0[j])),
        `/joint_states q${j + 1} = ${firstJoint.position[j]}, timeseries.csv: ${q0[j]}`);
    console.log('first /joint_states:', JSON.stringify(firstJoint.position), 'csv:', JSON.stringify(q0));
  }
  expect(firstTf && firstTf.transforms.length === 8, '/tf: not 8 frames');
  if (firstTf) {
    const f0 = firstTf.transforms[0];
    const qn = Math.hypot(f0.rotation.x, f0.rotation.y, f0.rotation.z, f0.rotation.w);
    expect(f0.parent_frame_id === 'world' && f0.child_frame_id === 'dh0', '/tf: frame names');
    expect(Math.abs(qn - 1) < 1e-9, `/tf: rotation not a unit quaternion (${qn})`);
  }
  expect(firstEvent && firstEvent.mode === 'tasks', `/collision_events: first mode ${firstEvent && firstEvent.mode}`);
  expect(taskErr && taskErr.labels.length === taskErr.error.length && taskErr.error.length > 0, '/task_errors');
  if (!failed) console.log('PASS: ' + file);
  process.exit(failed ? 1 : 0);
})().catch((e) => { console.error('FAIL: ' + (e.stack || e)); process.exit(1); });
