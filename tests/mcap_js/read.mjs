// A second, independent MCAP reader: the TypeScript library (@mcap/core's McapIndexedReader, which needs the
// summary: a finished file) with @mcap/support's decompression handlers (zstd, lz4, bz2).
// Usage: node read.mjs FILE.mcap  ->  {"counts": {topic: n}, "channels": {topic: {schema, message_encoding,
// schema_encoding}}, "metadata": [name...], "messages": n}
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";

const file = process.argv[2];
const handle = await open(file, "r");
const readable = {
  size: async () => BigInt((await handle.stat()).size),
  read: async (offset, length) => {
    const buffer = new Uint8Array(Number(length));
    const { bytesRead } = await handle.read(buffer, 0, Number(length), Number(offset));
    if (bytesRead !== Number(length)) throw new Error(`short read at ${offset}`);
    return buffer;
  },
};
const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers: await loadDecompressHandlers() });
const counts = {};
const channels = {};
for (const channel of reader.channelsById.values()) {
  const schema = reader.schemasById.get(channel.schemaId);
  channels[channel.topic] = {
    message_encoding: channel.messageEncoding,
    schema: schema ? schema.name : "",
    schema_encoding: schema ? schema.encoding : "",
  };
}
let messages = 0;
for await (const message of reader.readMessages()) {
  const topic = reader.channelsById.get(message.channelId).topic;
  counts[topic] = (counts[topic] ?? 0) + 1;
  messages += 1;
}
const metadata = [];
for await (const record of reader.readMetadata()) metadata.push(record.name);
await handle.close();
console.log(JSON.stringify({ counts, channels, metadata, messages }));
