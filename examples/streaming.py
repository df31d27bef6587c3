"""Streaming recognition: frames arrive a few at a time, actions are reported as soon as
they are decided, and the events are those of decoding the whole stream at once.

    python examples/streaming.py
"""

import numpy as np
import primitives as pm

X, y = pm.datasets.chess_moves(max_squares=2)
model = pm.PrimitiveLearner(grouping="equal").fit(X, y)

played = [5, 30, 61]  # three moves one after another, as a live recording would hold them
stream = np.concatenate([X[i] for i in played])
print(f"stream of {len(stream)} frames: {', '.join(y[i] for i in played)}")

rec = model.stream()  # pm.StreamRecognizer; latency and memory bounded by max_lag frames
events = []
for start in range(0, len(stream), 16):  # 16 frames at a time
    for ev in rec.push(stream[start : start + 16]):
        events.append(ev)
        if ev.kind == "action":
            print(f"  after frame {start + 16:>4}: {ev.name:<18} frames {ev.start}-{ev.stop}")
for ev in rec.close():  # decides the last frames
    events.append(ev)
    if ev.kind == "action":
        print(f"  at the end:        {ev.name:<18} frames {ev.start}-{ev.stop}")

actions = [ev.name for ev in events if ev.kind == "action"]
whole = model.stream()
at_once = list(whole.push(stream)) + list(whole.close())
print("recognised:", " ".join(actions))
print("same events as pushing the whole stream at once:", at_once == events)
