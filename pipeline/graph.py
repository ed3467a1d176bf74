"""The one place where nodes are wired.

    capture ──frames──┬──> skeleton ──joints──┬──────────────> publish_joints
                      ├──> face_detector ─faces─┐ (head)  (every n-th frame, own node)
                      │                       ├─(head)─┐
                      └──> skin <─────────────┘        │
                            │ skin ────────────> publish_object
                            └──> selector <─(joints)───┘
                                   │ poses
                                   └──> publish_hand ──published──> (lockstep: next frame)
                                                          └──> foxglove (server / MCAP; reads
                                                               frames, skin, joints)
    health: ticks, reads every node's statistics, drives the health state machine.

The skeleton and skin branches both wait on ``frames`` and run concurrently (skin off the event
loop); the selector fires on each skin result with the latest joints ("latest from each branch").
"""

from __future__ import annotations

from typing import Any

from pipeline.bus import Bus
from pipeline.config import Config
from pipeline.engine import Graph, MapStage, Side, Source, SourceStage, TimerStage
from pipeline.foxglove import FoxgloveNode
from pipeline.health import HealthMonitor
from pipeline.messages import frame_problem
from pipeline.publish import BranchPublisher, HandPublisher
from pipeline.select import SelectorNode
from pipeline.skeleton import SkeletonNode
from pipeline.skin.facedetect import FaceDetectorNode, last_due
from pipeline.skin.node import SkinNode
from pipeline.sources.replay import ReplaySource
from pipeline.sources.synthetic import SyntheticSource


def make_source(cfg: Config) -> Source:
    """The live source named by ``source.kind``."""
    sc = cfg.source
    if sc.kind == "synthetic":
        b = cfg.robot.base_from_camera
        view = (b.translation_m, b.rotation_xyzw) if sc.shared_world else None
        return SyntheticSource(sc.scenario, sc.resolution, sc.seed, sc.fps, cfg.robot.camera_position_m, process=True,
                               view=view, wall_clock=sc.shared_world)
    if sc.kind == "replay":
        assert sc.path is not None
        return ReplaySource(sc.path, realtime=sc.realtime, loop=sc.loop, speed=sc.speed)
    if sc.kind == "rosbag":
        from pipeline.sources.bagsource import RosbagSource

        assert sc.path is not None
        return RosbagSource(sc.path, cfg, realtime=sc.realtime, loop=sc.loop, speed=sc.speed)
    if sc.kind == "camera":
        from pipeline.sources.camera import CameraSource

        return CameraSource(sc.device)
    raise ValueError(f"unknown source kind {sc.kind!r}")


def _source_key(cfg: Config) -> tuple[Any, ...]:
    return (cfg.source, cfg.robot) if cfg.source.kind == "synthetic" else (cfg.source,)


class TrackingGraph(Graph):
    """The hand-tracking graph plus what the server reads: health, node stats, selection counts."""

    monitor: HealthMonitor
    selector: SelectorNode
    skin_node: SkinNode
    source_stage: SourceStage
    foxglove: FoxgloveNode

    def health(self) -> dict[str, Any]:
        h = self.monitor.health
        return {
            "state": h.state.value,
            "reason": h.reason,
            "nodes": self.node_stats(),
            "selected": dict(self.selector.selected),
            "skin_only": self.selector.skin_only,
            "clients": self.bus.stats(),
            "skin_thresholds": self.skin_node.tuner.snapshot() if self.config.skin.adaptive.enabled else None,
            "skin_calibration": self.skin_node.calibrator.snapshot(),
        }


def build_graph(config: Config, *, source: Source | None = None, bus: Bus | None = None,
                lockstep: bool = False, mcap: str | None = None) -> TrackingGraph:
    """Wire the graph. ``source`` overrides ``config.source`` (tests, offline tracking); ``mcap``:
    also write every frame's Foxglove channels to this MCAP file (offline: the frame is done only
    once written)."""
    bus = bus if bus is not None else Bus()
    g = TrackingGraph(config, bus, lockstep=lockstep)
    frames, joints, skin, faces = g.slot("frames"), g.slot("joints"), g.slot("skin"), g.slot("faces")
    poses, published = g.slot("poses"), g.slot("published")
    shown = g.slot("shown") if mcap is not None else None
    done = shown if shown is not None else published

    # A source the graph made is made again when its settings change; one handed in stays.
    g.source_stage = SourceStage(source or make_source(config), g, frames, done=done if lockstep else None,
                                 check=frame_problem, rebuild=(_source_key, make_source) if source is None else None)
    g.add(g.source_stage)
    g.add(MapStage(SkeletonNode(), g, frames, joints, threaded=False))
    g.add(MapStage(FaceDetectorNode(), g, frames, faces, sides=[joints]))
    g.skin_node = SkinNode()
    g.add(MapStage(g.skin_node, g, frames, skin, sides=[joints, Side(faces, last_due)]))
    g.selector = SelectorNode()
    g.add(MapStage(g.selector, g, skin, poses, sides=[joints], threaded=False))
    g.add(MapStage(HandPublisher(bus), g, poses, published, threaded=False))
    g.add(MapStage(BranchPublisher("publish_object", bus), g, skin, None, threaded=False))
    g.add(MapStage(BranchPublisher("publish_joints", bus), g, joints, None, threaded=False))
    # Foxglove (live server when foxglove.enabled, and/or the MCAP file): after the frame's pose.
    g.foxglove = FoxgloveNode(mcap)
    g.add(MapStage(g.foxglove, g, published, shown, sides=[frames, skin, joints]))
    g.monitor = HealthMonitor(g, g.source_stage.name, "poses")
    g.add(TimerStage(g.monitor, g, 0.1, reads=[poses]))
    return g
