// A Foxglove WebSocket client nobody in forkflow wrote: @foxglove/ws-protocol's FoxgloveClient
// over the `ws` package, offering only `foxglove.websocket.v1` (as Lichtblick does).
//
//   node client.mjs ws://127.0.0.1:PORT TOPIC
//
// Subscribes to TOPIC once it is advertised, decodes its first message as JSON, and waits until
// the four typed channels of the 3D panel are advertised too; then prints one JSON line:
// {protocol, server, channels: [{topic, schemaName, encoding}], message} and exits 0.
// Exits 1 (printing what it had) after 20 s or on a close or error.
// The package is CommonJS: its exports come as the default import.
import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;

const [url, topic] = process.argv.slice(2);
const TYPED = ["foxglove.LaserScan", "foxglove.FrameTransform", "foxglove.SceneUpdate", "foxglove.Grid"];
const ws = new WebSocket(url, [FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
const result = { protocol: null, server: null, channels: [], message: null };
let wanted = null;
let subscription = null;

function finish(code, why) {
  if (why) result.error = why;
  console.log(JSON.stringify(result));
  process.exit(code);
}

function complete() {
  const typed = new Set(result.channels.map((c) => c.schemaName));
  if (result.message !== null && TYPED.every((t) => typed.has(t))) finish(0);
}

client.on("open", () => {
  result.protocol = ws.protocol;
});
client.on("serverInfo", (info) => {
  result.server = info.name;
});
client.on("advertise", (channels) => {
  for (const c of channels) {
    result.channels.push({ topic: c.topic, schemaName: c.schemaName, encoding: c.encoding });
    if (c.topic === topic && wanted === null) {
      wanted = c.id;
      subscription = client.subscribe(c.id);
    }
  }
  complete();
});
client.on("status", (s) => {
  // The SDK may refuse a subscription that raced the channel's advertisement: ask again.
  if (wanted !== null && result.message === null && s.message.startsWith("Unknown channel ID")) {
    setTimeout(() => {
      subscription = client.subscribe(wanted);
    }, 50);
  }
});
client.on("message", ({ subscriptionId, data }) => {
  if (subscriptionId !== subscription || result.message !== null) return;
  result.message = JSON.parse(new TextDecoder().decode(data));
  complete();
});
client.on("error", (e) => finish(1, String(e)));
client.on("close", () => finish(1, "closed"));
setTimeout(() => finish(1, "timed out"), 20000);
