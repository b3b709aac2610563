"""Make ``switching_v1.mcap``: a small major-1 switching recording for the schema tests.

A byte-for-byte copy of the major-1 franze2015-lti reference of commit 47f1743 (before it
was re-recorded in major 2) keeping every message, metadata record and attachment but the
Foxglove scene (``/scene/sets``) and all sets beyond the first 3 of each family:

    git show 47f1743:recordings/franze2015-lti.mcap > /tmp/old_franze.mcap
    python tests/data/make_switching_v1.py /tmp/old_franze.mcap tests/data/switching_v1.mcap
"""

import collections
import sys

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer


def main(src: str, dst: str) -> None:
    with open(src, "rb") as f, open(dst, "wb") as g:
        r = make_reader(f)
        w = Writer(g, compression=CompressionType.ZSTD, chunk_size=64 * 1024)
        hdr = r.get_header()
        w.start(profile=hdr.profile, library=hdr.library)
        summ = r.get_summary()
        assert summ is not None
        schemas = {sid: w.register_schema(s.name, s.encoding, s.data)
                   for sid, s in summ.schemas.items()}
        chans = {cid: w.register_channel(c.topic, c.message_encoding,
                                         schemas.get(c.schema_id, 0), c.metadata)
                 for cid, c in summ.channels.items()}
        per: collections.Counter[str] = collections.Counter()
        for _s, c, m in r.iter_messages(log_time_order=False):
            if c.topic == "/scene/sets":
                continue
            if c.topic.startswith("/sets/"):
                per[c.topic] += 1
                if per[c.topic] > 3:
                    continue
            w.add_message(chans[c.id], m.log_time, m.data, m.publish_time, m.sequence)
        for md in r.iter_metadata():
            w.add_metadata(md.name, md.metadata)
        for a in r.iter_attachments():
            w.add_attachment(a.create_time, a.log_time, a.name, a.media_type, a.data)
        w.finish()


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
