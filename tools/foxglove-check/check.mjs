// Read an MCAP file the way Foxglove does and print what it found as one JSON object.
//
//   node check.mjs FILE.mcap [--stream]
//
// Indexed mode (the default) opens the file with @mcap/core's McapIndexedReader, as Foxglove
// does for a complete file; --stream reads it front to back with McapStreamReader, as Foxglove
// does for a file without a summary (a recording cut short). Chunks are decompressed with
// @mcap/support's handlers (zstd, lz4). Messages are decoded by their schema encoding:
// ros2msg + cdr with @foxglove/rosmsg and @foxglove/rosmsg2-serialization (what Foxglove's
// ROS 2 support uses), jsonschema + json with JSON.parse, each message validated against its
// channel's JSON Schema with ajv. Any message that does not decode, decodes with trailing
// bytes (schema and payload disagree) or fails its schema is listed under "errors".
import { open } from "node:fs/promises";

import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";
import { loadDecompressHandlers } from "@mcap/support";
import Ajv from "ajv";

const MAX_ERRORS = 50;

function summarise(value, depth = 0) {
  if (ArrayBuffer.isView(value)) return { $bytes: value.byteLength };
  if (typeof value === "bigint") return value.toString();
  if (Array.isArray(value)) {
    const head = value.slice(0, 40).map((v) => summarise(v, depth + 1));
    return value.length > 40 ? { $length: value.length, head } : head;
  }
  if (value !== null && typeof value === "object") {
    if (depth > 8) return "...";
    return Object.fromEntries(Object.entries(value).map(([k, v]) => [k, summarise(v, depth + 1)]));
  }
  return value;
}

function makeDecoder(schema, channel, ajv) {
  if (schema?.encoding === "ros2msg" && channel.messageEncoding === "cdr") {
    const text = new TextDecoder().decode(schema.data);
    const reader = new MessageReader(parse(text, { ros2: true }));
    return (data) => {
      const message = reader.readMessage(data);
      if (reader.lastReadHadTrailingBytes()) {
        throw new Error(`${reader.lastReadByteLength()} of ${data.byteLength} bytes decoded`);
      }
      return message;
    };
  }
  if (schema?.encoding === "jsonschema" && channel.messageEncoding === "json") {
    const validate = ajv.compile(JSON.parse(new TextDecoder().decode(schema.data)));
    return (data) => {
      const message = JSON.parse(new TextDecoder().decode(data));
      if (!validate(message)) throw new Error(ajv.errorsText(validate.errors));
      return message;
    };
  }
  throw new Error(`no Foxglove decoder for schema ${schema?.encoding} / messages ${channel.messageEncoding}`);
}

async function main() {
  const [path, mode] = process.argv.slice(2);
  if (!path) {
    console.error("usage: node check.mjs FILE.mcap [--stream]");
    process.exit(2);
  }
  const decompressHandlers = await loadDecompressHandlers();
  const ajv = new Ajv({ allErrors: true, strict: false });
  const out = { file: path, mode: mode === "--stream" ? "stream" : "indexed", channels: {}, errors: [] };
  const channels = new Map();
  const schemas = new Map();
  const decoders = new Map();

  const fail = (where, error) => {
    if (out.errors.length < MAX_ERRORS) out.errors.push(`${where}: ${error.message ?? error}`);
  };
  const onMessage = (message) => {
    const channel = channels.get(message.channelId);
    const entry = out.channels[channel.topic];
    entry.messages += 1;
    try {
      if (!decoders.has(channel.id)) decoders.set(channel.id, makeDecoder(schemas.get(channel.schemaId), channel, ajv));
      const decoded = decoders.get(channel.id)(message.data);
      entry.decoded += 1;
      entry.last = summarise(decoded);
      entry.first ??= entry.last;
    } catch (error) {
      fail(`${channel.topic} message ${entry.messages}`, error);
    }
  };
  const addChannel = (channel) => {
    channels.set(channel.id, channel);
    const schema = schemas.get(channel.schemaId);
    out.channels[channel.topic] ??= {
      schema: schema?.name ?? null,
      schemaEncoding: schema?.encoding ?? null,
      messageEncoding: channel.messageEncoding,
      messages: 0,
      decoded: 0,
    };
  };

  const handle = await open(path, "r");
  try {
    if (out.mode === "indexed") {
      const reader = await McapIndexedReader.Initialize({ readable: new FileHandleReadable(handle), decompressHandlers });
      out.profile = reader.header.profile;
      out.library = reader.header.library;
      out.chunks = reader.chunkIndexes.length;
      out.compression = [...new Set(reader.chunkIndexes.map((c) => c.compression))];
      for (const schema of reader.schemasById.values()) schemas.set(schema.id, schema);
      for (const channel of reader.channelsById.values()) addChannel(channel);
      for await (const message of reader.readMessages()) onMessage(message);
    } else {
      const reader = new McapStreamReader({ decompressHandlers });
      const { size } = await handle.stat();
      const buffer = new Uint8Array(size);
      await handle.read(buffer, 0, size, 0);
      reader.append(buffer);
      for (;;) {
        let record;
        try {
          record = reader.nextRecord();
        } catch (error) {
          out.stoppedAt = String(error.message ?? error);
          break;
        }
        if (record === undefined) break;
        if (record.type === "Header") [out.profile, out.library] = [record.profile, record.library];
        else if (record.type === "Schema") schemas.set(record.id, record);
        else if (record.type === "Channel") addChannel(record);
        else if (record.type === "Message") onMessage(record);
      }
      out.complete = reader.done();
    }
  } finally {
    await handle.close();
  }
  process.stdout.write(JSON.stringify(out) + "\n");
}

main().catch((error) => {
  console.error(`foxglove-check: ${error.stack ?? error}`);
  process.exit(1);
});
