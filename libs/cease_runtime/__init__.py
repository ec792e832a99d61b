"""Runtime: the Bus that services talk to, the msgpack codec, schema validation and the transports."""
