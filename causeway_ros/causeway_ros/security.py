"""SROS2 access control for the robot PC: one enclave per process, and the policy that grants each
node exactly the topics and services it uses (``hardware_config/security/policy.xml``).

On the robot PC (apt Jazzy, Fast DDS built with its security plugins) ``scripts/make_keystore.sh``
turns the policy into a keystore; with ``ROS_SECURITY_ENABLE=true``, ``ROS_SECURITY_STRATEGY=Enforce``
and ``ROS_SECURITY_KEYSTORE`` set, each node joins the domain only under its enclave
(``--ros-args --enclave <path>``, passed by ``causeway bringup`` and the launch files) and only for
what its profile grants: a process without an enclave — ``causeway replay``, a stray script, a
laptop on the same network — can neither command the arm nor publish instructions. Without
``ROS_SECURITY_ENABLE`` the enclave argument is ignored (the sim, CI: the PyPI Fast DDS has no
security plugins), so the same command lines run everywhere.

The policy file format is SROS2's (policy.xsd, version 0.2.0): ``<enclaves><enclave path>
<profiles><profile ns node>`` with ``<topics publish|subscribe="ALLOW">``,
``<services reply|request="ALLOW">`` and ``<actions call="ALLOW">``; names here are fully
qualified. ``tests/integration/test_security_policy.py`` checks it against the graph the nodes
create.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from causeway_core.paths import REPO_ROOT

POLICY_VERSION = "0.2.0"
# executable (or CLI verb) -> enclave; the CLI's operator verbs share one
ENCLAVES: dict[str, str] = {
    "policy_node": "/causeway/policy_node",
    "xarm_driver": "/causeway/xarm_driver",
    "recorder": "/causeway/recorder",
    "scene_publisher": "/causeway/scene_publisher",
    "tag_localizer": "/causeway/tag_localizer",
    "status_monitor": "/causeway/status_monitor",
    "operator": "/causeway/operator",  # causeway instruct / arm / scene teach / calibrate
}
KINDS = ("publish", "subscribe", "reply", "request")
# what an action client is made of on the graph (SROS2's permissions template: <actions call>)
ACTION_SERVICES = ("send_goal", "cancel_goal", "get_result")
ACTION_TOPICS = ("feedback", "status")


def policy_file() -> Path:
    """hardware_config/security/policy.xml (the installed share copy when there is one)."""
    try:
        from ament_index_python.packages import get_package_share_directory

        installed = Path(get_package_share_directory("hardware_config")) / "security" / "policy.xml"
        if installed.is_file():
            return installed
    except Exception:  # noqa: BLE001 — not installed: the source tree's
        pass
    return REPO_ROOT / "hardware_config" / "security" / "policy.xml"


def enclave_args(executable: str) -> list[str]:
    """``['--enclave', path]`` for a node of the stack (to follow ``--ros-args``), [] for others."""
    return ["--enclave", ENCLAVES[executable]] if executable in ENCLAVES else []


def operator_init_args() -> list[str]:
    """``rclpy.init(args=...)`` of the CLI's operator verbs (instruct, arm, scene teach): their enclave."""
    return ["causeway", "--ros-args", *enclave_args("operator")]


@dataclass
class Grants:
    """What one node may do: fully qualified topic names it may publish / subscribe, service names
    it may serve (reply) / call (request)."""

    publish: set[str] = field(default_factory=set)
    subscribe: set[str] = field(default_factory=set)
    reply: set[str] = field(default_factory=set)
    request: set[str] = field(default_factory=set)


class PolicyError(ValueError):
    pass


def _qualified(name: str, ns: str, node: str) -> str:
    """The fully qualified name SROS2's permissions template makes of a policy entry."""
    name = name.strip()
    base = ns if ns.endswith("/") else ns + "/"
    if name.startswith("/"):
        return name
    if name.startswith("~"):
        return base + node + name[1:]
    return base + name


def load_policy(path: str | Path | None = None) -> dict[str, dict[str, Grants]]:
    """{enclave path: {fully qualified node name: Grants}} of an SROS2 policy file; raises
    PolicyError on anything SROS2 would refuse (version, structure, qualifiers other than ALLOW)."""
    path = Path(path) if path is not None else policy_file()
    root = ET.parse(path).getroot()
    if root.tag != "policy" or root.get("version") != POLICY_VERSION:
        raise PolicyError(f"{path}: not an SROS2 policy of version {POLICY_VERSION} (<policy version=...>)")
    enclaves = root.find("enclaves")
    if enclaves is None or len(enclaves) == 0:
        raise PolicyError(f"{path}: no <enclaves>")
    out: dict[str, dict[str, Grants]] = {}
    for enclave in enclaves:
        epath = enclave.get("path")
        if enclave.tag != "enclave" or not epath or epath in out:
            raise PolicyError(f"{path}: <enclave> without a unique path ({epath!r})")
        nodes: dict[str, Grants] = {}
        for profiles in enclave.findall("profiles"):
            for profile in profiles.findall("profile"):
                ns, name = profile.get("ns"), profile.get("node")
                if ns is None or not name:
                    raise PolicyError(f"{path}: enclave {epath}: <profile> needs ns and node")
                grants = nodes.setdefault(_qualified(name, ns, ""), Grants())
                for group in profile:
                    entries = {"topics": "topic", "services": "service", "actions": "action"}.get(group.tag)
                    if entries is None:
                        raise PolicyError(f"{path}: enclave {epath}: <{group.tag}> is not an SROS2 grant")
                    for kind, value in group.attrib.items():
                        allowed = ("call",) if group.tag == "actions" else KINDS
                        if kind not in allowed or value != "ALLOW":
                            raise PolicyError(f"{path}: enclave {epath}: {group.tag} {kind}={value!r} (only ALLOW "
                                              f"grants of {allowed}: everything else is denied by default)")
                        names = [_qualified(e.text or "", ns, name) for e in group.findall(entries)]
                        if group.tag == "actions":  # an action client is these services and topics
                            for action in names:
                                grants.request.update(f"{action}/_action/{s}" for s in ACTION_SERVICES)
                                grants.subscribe.update(f"{action}/_action/{t}" for t in ACTION_TOPICS)
                        else:
                            getattr(grants, kind).update(names)
        out[epath] = nodes
    return out
