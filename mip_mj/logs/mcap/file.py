"""An MCAP file written record by record (https://mcap.dev/spec): header, schemas and
channels, metadata and attachments in the data section as they come, one prebuilt chunk
(:mod:`mip_mj.logs.mcap.chunk`) with its message indexes per call, then at :meth:`finish`
the data end, the summary section (schemas, channels, statistics, chunk, attachment and
metadata indexes, summary offsets), the footer and the closing magic.

The small records are serialized by ``mcap.records``; offsets are counted here, so the
file is only ever appended to.
"""

from __future__ import annotations

import struct
from typing import BinaryIO

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

from mip_mj.logs.mcap.chunk import Chunk, crc32


def serialize(*records: McapRecord) -> bytes:
    builder = RecordBuilder()
    for r in records:
        r.write(builder)
    return builder.end()


class McapFile:
    """Appends MCAP records to ``stream`` (binary, positioned at its start)."""

    def __init__(self, stream: BinaryIO, library: str) -> None:
        self.stream = stream
        self.pos, self.crc = 0, 0  # bytes written; CRC-32 of the data section so far
        self.schemas: list[Schema] = []
        self.channels: list[Channel] = []
        self.chunk_indexes: list[ChunkIndex] = []
        self.attachment_indexes: list[AttachmentIndex] = []
        self.metadata_indexes: list[MetadataIndex] = []
        self.stats = Statistics(attachment_count=0, channel_count=0, channel_message_counts={}, chunk_count=0,
                                message_count=0, message_end_time=0, message_start_time=0, metadata_count=0,
                                schema_count=0)
        self._write(MCAP0_MAGIC + serialize(Header(profile="", library=library)))

    def _write(self, data: bytes) -> int:
        """Append ``data``; returns the offset it starts at."""
        at = self.pos
        self.stream.write(data)
        self.pos += len(data)
        self.crc = crc32(data, self.crc)
        return at

    def schema(self, name: str, encoding: str, data: bytes) -> int:
        s = Schema(id=len(self.schemas) + 1, name=name, encoding=encoding, data=data)
        self.schemas.append(s)
        self.stats.schema_count += 1
        self._write(serialize(s))
        return s.id

    def channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str] | None = None) -> int:
        c = Channel(id=len(self.channels) + 1, topic=topic, message_encoding=message_encoding, schema_id=schema_id,
                    metadata=metadata or {})
        self.channels.append(c)
        self.stats.channel_count += 1
        self._write(serialize(c))
        return c.id

    def metadata(self, name: str, record: dict[str, str]) -> None:
        data = serialize(Metadata(name=name, metadata=record))
        self.metadata_indexes.append(MetadataIndex(offset=self._write(data), length=len(data), name=name))
        self.stats.metadata_count += 1

    def attachment(self, name: str, media_type: str, data: bytes, log_time: int, create_time: int) -> None:
        rec = serialize(Attachment(create_time=create_time, log_time=log_time, name=name, media_type=media_type,
                                   data=data))
        self.attachment_indexes.append(AttachmentIndex(offset=self._write(rec), length=len(rec),
                                                       create_time=create_time, log_time=log_time,
                                                       data_size=len(data), name=name, media_type=media_type))
        self.stats.attachment_count += 1

    def chunk(self, chunk: Chunk) -> None:
        """The chunk record followed by its message indexes."""
        record = chunk.record()
        start = self._write(record)
        index_start = self.pos
        offsets = {}
        for cid, index in chunk.message_indexes.items():
            offsets[cid] = self._write(index)
        self.chunk_indexes.append(ChunkIndex(
            message_start_time=chunk.start_time, message_end_time=chunk.end_time, chunk_start_offset=start,
            chunk_length=len(record), message_index_offsets=offsets, message_index_length=self.pos - index_start,
            compression=chunk.compression, compressed_size=len(chunk.data), uncompressed_size=chunk.uncompressed_size))
        st = self.stats
        st.message_start_time = chunk.start_time if not st.message_count else min(st.message_start_time,
                                                                                   chunk.start_time)
        st.message_end_time = max(st.message_end_time, chunk.end_time)
        for cid, n in chunk.counts.items():
            st.channel_message_counts[cid] = st.channel_message_counts.get(cid, 0) + n
            st.message_count += n
        st.chunk_count += 1

    def finish(self) -> None:
        """Data end, summary section, footer and magic: the file is complete."""
        self._write(serialize(DataEnd(data_section_crc=self.crc)))
        summary_start = self.pos
        groups = [(Opcode.SCHEMA, self.schemas), (Opcode.CHANNEL, self.channels), (Opcode.STATISTICS, [self.stats]),
                  (Opcode.CHUNK_INDEX, self.chunk_indexes), (Opcode.ATTACHMENT_INDEX, self.attachment_indexes),
                  (Opcode.METADATA_INDEX, self.metadata_indexes)]
        summary, offsets = b"", []
        for opcode, records in groups:
            if records:
                data = serialize(*records)
                offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + len(summary),
                                             group_length=len(data)))
                summary += data
        offset_start = summary_start + len(summary)
        summary += serialize(*offsets)
        # the footer's CRC covers the summary and the footer's fields up to the CRC itself
        footer_head = struct.pack("<BQQQ", Opcode.FOOTER, 8 + 8 + 4, summary_start, offset_start)
        crc = crc32(footer_head, crc32(summary))
        self._write(summary + serialize(Footer(summary_start=summary_start, summary_offset_start=offset_start,
                                               summary_crc=crc)) + MCAP0_MAGIC)

