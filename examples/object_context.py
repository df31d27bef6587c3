"""Object-context learning on the tabletop simulator (thesis Ch. 5): the primitives are
learnt in the object's space from the moments the object moves, the hand's trajectory is
segmented by them (approach, primitives, retrieve), and sequences of several actions are
split by the approximate method.

    python examples/object_context.py
"""

import numpy as np
import primitives as pm

# 13 subjects pushing (p) and moving (m) a box right, left, forward, down; hand and object in mm
ds = pm.datasets.tabletop(
    simple={k: 12 for k in ("pr", "pl", "pf", "pd", "mr", "ml", "mf", "md")},
    complex={"ml-pd": 3, "pr-mf": 3},
    random_state=1,
)
simple = np.array([not i["complex"] for i in ds.info])
train = simple & (np.arange(len(ds)) % 3 != 0)
test = simple & ~train

ocl = pm.ObjectContextLearner(rate=100.0).fit([d for d, t in zip(ds.X, train) if t], ds.y[train])
inner = ocl.object_learner_
print(
    f"{train.sum()} demonstrations -> {inner.n_states_} object-space states, "
    f"{len(inner.primitives_)} primitives ({len(inner.shared_primitives_)} shared), "
    f"{len(inner.action_classes_)} action classes"
)
for c in inner.action_classes_:
    print(f"  {c.label}: {' '.join(c.paths[0])}")

held = [d for d, t in zip(ds.X, test) if t]
pred = ocl.predict(held)
print(f"held-out simple actions: accuracy {pm.evaluate.accuracy(ds.y[test], pred):.3f} over {len(held)}")

demo = held[0]
print(f"segments of one '{demo.label}' over its {len(demo.hand)} hand frames:")
for s in ocl.segment(demo):
    print(f"  {s.name:>9} {s.start:>4}-{s.stop}")

sequences = [d for d, s in zip(ds.X, simple) if not s]
found = ocl.predict(sequences, method="approximate")
for d, p in zip(sequences, found):
    print(f"sequence '{d.label}' recognised as '{p}'")
print(f"complex sequences: {np.mean([d.label == p for d, p in zip(sequences, found)]):.3f} correct")
