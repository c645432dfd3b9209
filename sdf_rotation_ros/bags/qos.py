"""QoS profiles as rosbag2 Jazzy records them (``offered_qos_profiles``): parsing and YAML."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from .cdr import _NS
from .errors import BagError

# RMW_DURATION_INFINITE, what Fast DDS reports for an unset deadline/lifespan/lease.
INFINITE_NS = 2**63 - 1
_U64_MAX = 2**64 - 1
# Names as rmw_qos_*_to_str() gives them (what rosbag2 >= Jazzy writes), indexed by the rmw
# enum value (what bag versions <= 8 wrote).
_HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
_RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
_DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
_LIVELINESS = ("system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown",
               "best_available")


@dataclass(frozen=True)
class QosProfile:
    """One offered QoS profile as rosbag2 stores it; durations in ns (``INFINITE_NS``: unset)."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def yaml_lines(self) -> list[str]:
        """The profile as the lines of one YAML sequence item, in rosbag2's key order."""
        def duration(key: str, ns: int) -> list[str]:
            sec, nsec = divmod(ns, _NS)
            return [f"  {key}:", f"    sec: {sec}", f"    nsec: {nsec}"]

        return [
            f"- history: {self.history}",
            f"  depth: {self.depth}",
            f"  reliability: {self.reliability}",
            f"  durability: {self.durability}",
            *duration("deadline", self.deadline_ns),
            *duration("lifespan", self.lifespan_ns),
            f"  liveliness: {self.liveliness}",
            *duration("liveliness_lease_duration", self.liveliness_lease_duration_ns),
            "  avoid_ros_namespace_conventions: "
            + ("true" if self.avoid_ros_namespace_conventions else "false"),
        ]


def _policy(value: Any, names: tuple[str, ...], what: str) -> str:
    if isinstance(value, int) and not isinstance(value, bool) and 0 <= value < len(names):
        return names[value]
    name = getattr(value, "name", value)  # an rclpy policy enum
    if isinstance(name, str) and name.lower() in names:
        return name.lower()
    raise BagError(f"QoS {what}: {value!r} is not one of {', '.join(names)}")


def _duration_ns(value: Any, what: str) -> int:
    if isinstance(value, dict):
        try:
            return int(value["sec"]) * _NS + int(value["nsec"])
        except (KeyError, TypeError, ValueError):
            raise BagError(f"QoS {what}: expected {{sec, nsec}}, got {value!r}") from None
    ns = getattr(value, "nanoseconds", value)  # an rclpy Duration
    if isinstance(ns, int) and not isinstance(ns, bool) and ns >= 0:
        return ns
    raise BagError(f"QoS {what}: expected a duration, got {value!r}")


def _parse_qos_words(spec: str) -> QosProfile:
    fields: dict[str, Any] = {}
    words = spec.replace(",", " ").split()
    i = 0
    while i < len(words):
        w = words[i].lower()
        if w in ("keep_last", "keep_all"):
            fields["history"] = w
            if w == "keep_last" and i + 1 < len(words) and words[i + 1].isdigit():
                fields["depth"] = int(words[i + 1])
                i += 1
            elif w == "keep_all":
                fields["depth"] = 0
        elif w == "depth" and i + 1 < len(words) and words[i + 1].isdigit():
            fields["depth"] = int(words[i + 1])
            i += 1
        elif w.isdigit():
            fields["depth"] = int(w)
        elif w in ("reliable", "best_effort"):
            fields["reliability"] = w
        elif w in ("volatile", "transient_local"):
            fields["durability"] = w
        elif w in ("automatic", "manual_by_topic"):
            fields["liveliness"] = w
        else:
            raise BagError(
                f"QoS {spec!r}: unknown word {words[i]!r} (known: reliable, best_effort, "
                "volatile, transient_local, keep_last [N], keep_all, depth N, automatic, "
                "manual_by_topic)")
        i += 1
    return QosProfile(**fields)


def _one_qos(spec: Any) -> QosProfile:
    if isinstance(spec, QosProfile):
        return spec
    if isinstance(spec, str):
        return _parse_qos_words(spec)
    if isinstance(spec, dict):
        get = spec.get
        lease = get("liveliness_lease_duration", INFINITE_NS)
        return QosProfile(
            history=_policy(get("history", "keep_last"), _HISTORY, "history"),
            depth=int(get("depth", 10)),
            reliability=_policy(get("reliability", "reliable"), _RELIABILITY, "reliability"),
            durability=_policy(get("durability", "volatile"), _DURABILITY, "durability"),
            deadline_ns=_duration_ns(get("deadline", INFINITE_NS), "deadline"),
            lifespan_ns=_duration_ns(get("lifespan", INFINITE_NS), "lifespan"),
            liveliness=_policy(get("liveliness", "automatic"), _LIVELINESS, "liveliness"),
            liveliness_lease_duration_ns=_duration_ns(lease, "liveliness_lease_duration"),
            avoid_ros_namespace_conventions=bool(get("avoid_ros_namespace_conventions",
                                                     False)),
        )
    if hasattr(spec, "reliability") and hasattr(spec, "deadline"):  # an rclpy QoSProfile
        return QosProfile(
            history=_policy(spec.history, _HISTORY, "history"),
            depth=int(spec.depth),
            reliability=_policy(spec.reliability, _RELIABILITY, "reliability"),
            durability=_policy(spec.durability, _DURABILITY, "durability"),
            deadline_ns=_duration_ns(spec.deadline, "deadline"),
            lifespan_ns=_duration_ns(spec.lifespan, "lifespan"),
            liveliness=_policy(spec.liveliness, _LIVELINESS, "liveliness"),
            liveliness_lease_duration_ns=_duration_ns(spec.liveliness_lease_duration,
                                                      "liveliness_lease_duration"),
            avoid_ros_namespace_conventions=bool(spec.avoid_ros_namespace_conventions),
        )
    raise BagError(f"QoS: cannot interpret {spec!r}")


def qos_profiles(spec: Any) -> list[QosProfile]:
    """Offered QoS profiles from a spec: words (``"reliable keep_last 10 volatile"``), a
    :class:`QosProfile`, an rclpy ``QoSProfile``, a dict as in ``metadata.yaml``, or a list
    of these (one per publisher)."""
    if isinstance(spec, (list, tuple)):
        return [_one_qos(s) for s in spec]
    return [_one_qos(spec)]


def _qos_yaml(profiles: Sequence[QosProfile]) -> str:
    """What rosbag2 puts in the channel metadata: YAML::Dump of the profile sequence."""
    if not profiles:
        return "[]"
    return "\n".join(line for p in profiles for line in p.yaml_lines())
