"""Reads a recording with the official MCAP reader and says what a viewer finds in it.

Prints one JSON line: the chunks' compressions, and per channel its schema name and encoding, its
message encoding and message count; each protobuf channel's first and last messages decoded by
mcap-protobuf-support from the schema the file carries (as protobuf's JSON mapping).
"""

import json
import sys

from google.protobuf.json_format import MessageToDict
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def main():
    path = sys.argv[1]
    decoders = DecoderFactory()
    channels = {}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        compressions = sorted({c.compression for c in summary.chunk_indexes}) if summary else []
        for schema, channel, message in reader.iter_messages():
            c = channels.setdefault(channel.topic, {
                "schema": schema.name if schema else None,
                "schema_encoding": schema.encoding if schema else None,
                "message_encoding": channel.message_encoding,
                "count": 0,
            })
            c["count"] += 1
            if schema is not None and schema.encoding == "protobuf":
                decode = decoders.decoder_for(channel.message_encoding, schema)
                decoded = MessageToDict(decode(message.data))
                c.setdefault("first", decoded)
                c["last"] = decoded
    print(json.dumps({"compressions": compressions, "channels": channels}))


if __name__ == "__main__":
    main()
