"""Names of the MCAP layout that the writer (`mcap_sink`) and the reader share (SPEC §3)."""

ENCODING = "protobuf"
"""Schema and message encoding of every oatrace channel."""
RUN_METADATA = "oatrace"
"""Name of the metadata record with the run's keys (schema_major, experiment, seed, ...)."""
CONFIG_ATTACHMENT = "config.toml"
"""Name of the attachment holding the experiment config."""
CHANNEL_METADATA = "oatrace.channel"
"""Metadata records named ``oatrace.channel/<id>`` (id, topic, schema, encoding) repeat each
channel record outside the chunks: a lost chunk then does not orphan the later messages of
the channels it defined (the reader maps them from these records). One name per channel,
so tools that merge metadata by name (rerun) see no duplicate keys; recordings made before
named every such record ``oatrace.channel``, which the reader still reads."""


def channel_metadata_name(channel_id: int) -> str:
    """The name of the channel metadata record of ``channel_id`` (``oatrace.channel/<id>``)."""
    return f"{CHANNEL_METADATA}/{channel_id}"


def is_channel_metadata(name: str) -> bool:
    """A channel metadata record, of either naming."""
    return name == CHANNEL_METADATA or name.startswith(CHANNEL_METADATA + "/")
