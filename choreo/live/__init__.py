"""choreo live: a dancer that dances to the music as it plays.

:class:`LiveDancer` (audio blocks in, one finished pose per 30-fps frame out, strictly causally) on the
motion graph's causal planner (:mod:`choreo.generators.graph.live`) and the online rhythm
(:class:`OnlineRhythm`); :mod:`.sources` (file, stdin, mic), :mod:`.session` (a run with its outputs),
:mod:`.serve` (the web page), :mod:`.osc`. Heavy parts are imported when first used."""

from __future__ import annotations

from .frames import LiveFrame

__all__ = ["LiveDancer", "LiveFrame", "OnlineRhythm"]


def __getattr__(name: str):
    if name == "LiveDancer":
        from .dancer import LiveDancer

        return LiveDancer
    if name == "OnlineRhythm":
        from .rhythm import OnlineRhythm

        return OnlineRhythm
    raise AttributeError(name)
