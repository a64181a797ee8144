#!/usr/bin/env python3
"""make readme-view (also part of make reproduce): the README's 3D-view evidence, generated from a real run.

A `make demo`-like lockstep graph (ANNR working, circle, 6 s, recorder on) into bags/readme_view_<UTC>/; from its bag:
  docs/figures/view/frame.png   coop_bag animate's frame at t = 6 s (arms, disc, desired path, estimated bases)
  docs/figures/view/view.json   what a Foxglove 3D panel gets from the bag: the 3D-view topics and their message
                                counts, the frames on /tf, and how far /tf's composed gripper lands from the disc's
                                grasp point (the TF-chain test's quantity), per arm
"""
from __future__ import annotations

import json
import os
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    from coop_bringup import graph
    from coop_analysis.animate import animate
    from coop_analysis.metrics import load_bag
    from coop_analysis.tfcheck import chain_residuals, tf_by_step
    from coop_common import contract as C
    import yaml
    stamp = time.strftime("%Y%m%d_%H%M%S", time.gmtime())
    bag, codes, _ = graph.run(duration=6.0, name=f"readme_view_{stamp}", bag_root=os.path.join(ROOT, "bags"),
                              timeout=300, progress=False)
    if any(c != 0 for n, c in codes.items() if n != "graph"):
        raise SystemExit(f"readme_view: the run failed: {codes}")
    out = os.path.join(ROOT, "docs", "figures", "view")
    os.makedirs(out, exist_ok=True)
    run = load_bag(bag)
    png = animate(run, os.path.join(out, "frame.png"), t_to=6.0, title="coop_bag animate, t = 6 s")
    tf, static = tf_by_step(bag)
    meta = yaml.safe_load(open(os.path.join(bag, "metadata.yaml")))["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    worst = chain_residuals(tf, list(run.arms))
    view = {"bag": os.path.relpath(bag, ROOT), "generated": stamp,
            "view_topics": {t: n for t, n in sorted(counts.items()) if C.is_view_topic(t)},
            "tf_frames": sorted({f for frames in tf.values() for f in frames} | {s.child_frame_id for s in static}),
            "gripper_to_grasp_max_mm": {str(a): round(v * 1e3, 4) for a, v in worst.items()},
            "frame_png": os.path.relpath(png, ROOT)}
    json.dump(view, open(os.path.join(out, "view.json"), "w"), indent=1)
    print(json.dumps(view, indent=1))


if __name__ == "__main__":
    main()
