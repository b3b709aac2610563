"""Names of the MCAP layout that the writer (`mcap_sink`) and the reader share (SPEC §3)."""

ENCODING = "protobuf"
"""Schema and message encoding of every oatrace channel."""
RUN_METADATA = "oatrace"
"""Name of the metadata record with the run's keys (schema_major, experiment, seed, ...)."""
CONFIG_ATTACHMENT = "config.toml"
"""Name of the attachment holding the experiment config."""
CHANNEL_METADATA = "oatrace.channel"
"""Metadata records of this name (id, topic, schema, encoding) repeat each channel record
outside the chunks: a lost chunk then does not orphan the later messages of the channels
it defined (the reader maps them from these records)."""
