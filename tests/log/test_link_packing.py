"""A lossless recorder link (``hilbridge sim --log-process``) packs its records as they come,
between pumps, and drops none however far the bytes waiting then run past ``max_backlog``: its
pump waits for the pipe instead."""

from __future__ import annotations

import math
from pathlib import Path

from hilbridge.log.reader import open_log
from hilbridge.log.sink import _PACK_AT, RecorderLink


def test_a_lossless_link_packs_between_pumps_and_drops_nothing(tmp_path: Path) -> None:
    out = tmp_path / "packed.mcap"
    link = RecorderLink(out, lossless=True, max_backlog=16 << 10, flush_interval_s=math.inf)
    link.wait_started()
    cid = link.channel("/truth/state", "hilbridge.TruthState")
    fmt = '{"t":%r,"k":%d,"pad":"%s"}'
    sent = []
    for k in range(6000):
        values = (k / 1000, k, "x" * 40)
        link.write_format(cid, k * 1_000_000, fmt, values)
        sent.append((fmt % values).encode())
        assert len(link._pending) < _PACK_AT  # packed as they come, not left for the pump
        if k % 2000 == 1999:  # by now far more than max_backlog bytes wait
            link.pump()
    link.close()
    assert link.dropped == 0 and link.messages == 6000
    with open_log(str(out)) as log:
        got = [(m.log_time_ns, m.data) for m in log.iter_messages(["/truth/state"], raw=True)]
    assert got == [(k * 1_000_000, data) for k, data in enumerate(sent)]
