"""MCAP recording of every run: the channel mapping and Foxglove conversions (:mod:`recordings.channels`), the
writer (:mod:`recordings.writer`), the reader (:mod:`recordings.reader`) and the recorder process
(:mod:`recordings.recorder`). See docs/RECORDINGS.md."""
