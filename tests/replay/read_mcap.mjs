// Independent check of the project's MCAP files with the @mcap/core TypeScript library:
// prints, per file, the header, schemas, channels, statistics, metadata names and the
// number of messages per topic whose data parses as JSON with t_ns equal to log_time.
import { McapIndexedReader } from "@mcap/core";
import { decompress } from "fzstd";
import { open } from "node:fs/promises";

async function readFile(path) {
  const handle = await open(path, "r");
  const size = BigInt((await handle.stat()).size);
  const readable = {
    size: async () => size,
    read: async (offset, length) => {
      const buf = new Uint8Array(Number(length));
      await handle.read(buf, 0, Number(length), Number(offset));
      return buf;
    },
  };
  const reader = await McapIndexedReader.Initialize({
    readable,
    decompressHandlers: { zstd: (data, size) => decompress(data, new Uint8Array(Number(size))) },
  });
  const schemas = [...reader.schemasById.values()].map((s) => ({
    name: s.name,
    encoding: s.encoding,
    title: JSON.parse(new TextDecoder().decode(s.data)).title,
  }));
  const channels = [...reader.channelsById.values()].map((c) => ({
    topic: c.topic,
    messageEncoding: c.messageEncoding,
    schema: reader.schemasById.get(c.schemaId)?.name,
  }));
  const counts = {};
  const json = {};
  for await (const m of reader.readMessages()) {
    const topic = reader.channelsById.get(m.channelId).topic;
    counts[topic] = (counts[topic] ?? 0) + 1;
    const text = new TextDecoder().decode(m.data);
    JSON.parse(text);
    // t_ns exceeds 2^53, so it is compared as digits, not as a JavaScript number.
    const tNs = text.match(/"t_ns":(\d+)/);
    if (tNs && BigInt(tNs[1]) === m.logTime) json[topic] = (json[topic] ?? 0) + 1;
  }
  const metadata = [];
  for await (const md of reader.readMetadata()) metadata.push(md.name);
  await handle.close();
  return {
    library: reader.header.library,
    schemas,
    channels,
    counts,
    logTimeMatches: json,
    statisticsMessageCount: Number(reader.statistics?.messageCount ?? -1),
    metadata,
  };
}

const out = {};
for (const path of process.argv.slice(2)) out[path] = await readFile(path);
console.log(JSON.stringify(out));
