"""Security: Meshcat on the loopback interface only, no run opens a network connection, and YAML
is read by the safe, typed loader only (no object construction from a file).
"""

from __future__ import annotations

import ipaddress
import os
import re
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from diagrams.cli import EXIT_OK, main
from diagrams.simulation import local_meshcat

REPO = Path(__file__).resolve().parents[1]
PACKAGES = ("controllers", "diagrams", "report")
RUN_WITH_RECORDING = "mission: uvms\nduration_s: 0.3\n"  # the default records through Meshcat


def listening_addresses(port: int) -> list[str]:
    """Local addresses of the TCP sockets listening on ``port`` (Linux ``/proc/net/tcp{,6}``)."""
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            local, _, state = line.split()[1:4]
            address, port_hex = local.split(":")
            if state != "0A" or int(port_hex, 16) != port:  # 0A: LISTEN
                continue
            raw = bytes.fromhex(address)
            # /proc prints each 32-bit word in host (little-endian) order.
            raw = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
            found.append(str(ipaddress.ip_address(raw)))
    return found


def is_loopback(address: str) -> bool:
    ip = ipaddress.ip_address(address)
    if ip.version == 6 and ip.ipv4_mapped is not None:
        ip = ip.ipv4_mapped
    return ip.is_loopback


@pytest.mark.skipif(not os.path.exists("/proc/net/tcp"), reason="reads Linux /proc/net/tcp")
def test_meshcat_listens_on_loopback_only():
    meshcat = local_meshcat()
    addresses = listening_addresses(meshcat.port())
    assert addresses, "Meshcat is not listening at all"
    assert all(is_loopback(a) for a in addresses), addresses
    assert meshcat.web_url().startswith("http://localhost:")


def test_listening_address_reader_sees_a_wildcard_socket():
    """The reader above would let a wildcard listener through if it misread /proc: check it does not."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("0.0.0.0", 0))
        s.listen()
        assert listening_addresses(s.getsockname()[1]) == ["0.0.0.0"]
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        assert listening_addresses(s.getsockname()[1]) == ["127.0.0.1"]


def test_every_meshcat_of_the_package_is_made_local():
    """No module builds a ``Meshcat(...)`` itself: they all go through ``local_meshcat``."""
    offenders = []
    for package in PACKAGES:
        for path in (REPO / package).rglob("*.py"):
            for n, line in enumerate(path.read_text().splitlines(), 1):
                if re.search(r"\bMeshcat\(", line) and "def local_meshcat" not in line:
                    offenders.append(f"{path.relative_to(REPO)}:{n}: {line.strip()}")
    assert len(offenders) == 1 and offenders[0].startswith("diagrams/simulation.py:"), offenders
    assert offenders[0].endswith("return Meshcat(params)")


# ----- no run opens a network connection -----------------------------------------------------------
class OutboundGuard:
    """An audit hook refusing, in this process while ``armed``, every ``connect`` to a non-loopback
    address and every lookup of a name other than localhost (a hook cannot be removed: it disarms)."""

    def __init__(self):
        self.armed = False
        self.refused: list[str] = []
        sys.addaudithook(self._hook)

    def _hook(self, event: str, args) -> None:
        if not self.armed:
            return
        if event == "socket.connect":
            address = args[1]
            if isinstance(address, tuple) and not self._local(address[0]):
                self.refused.append(f"connect {address}")
                raise ConnectionRefusedError(f"test guard: outbound connection to {address} refused")
        elif event == "socket.getaddrinfo":
            host = args[0]
            if host not in (None, b"", "") and not self._local(host) and not self._literal(host):
                self.refused.append(f"getaddrinfo {host!r}")
                raise socket.gaierror(f"test guard: name lookup of {host!r} refused")

    @staticmethod
    def _literal(host) -> bool:
        """An IP address (looking it up sends nothing; its connect is checked)."""
        try:
            ipaddress.ip_address(host.decode() if isinstance(host, bytes) else str(host))
            return True
        except ValueError:
            return False

    @staticmethod
    def _local(host) -> bool:
        host = host.decode() if isinstance(host, bytes) else str(host)
        if host == "localhost":
            return True
        try:
            return is_loopback(host)
        except ValueError:
            return False


_GUARD = OutboundGuard()


@pytest.fixture
def outbound_refused():
    _GUARD.refused.clear()
    _GUARD.armed = True
    try:
        yield _GUARD
    finally:
        _GUARD.armed = False


def test_the_guard_refuses_outbound_and_lets_loopback_through(outbound_refused):
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection(("192.0.2.1", 80), timeout=1)  # TEST-NET-1: never routed
    with pytest.raises(socket.gaierror):
        socket.getaddrinfo("example.com", 80)
    assert outbound_refused.refused == ["connect ('192.0.2.1', 80)", "getaddrinfo 'example.com'"]
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        socket.create_connection(server.getsockname(), timeout=1).close()


def test_a_mission_runs_with_every_outbound_connection_refused(tmp_path, outbound_refused, capsys):
    path = tmp_path / "offline.yaml"
    path.write_text(RUN_WITH_RECORDING)
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == EXIT_OK
    assert outbound_refused.refused == []  # nothing even tried
    assert (tmp_path / "out" / "recording.html").stat().st_size > 100_000
    capsys.readouterr()


def _network_namespace_works() -> bool:
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return False
    probe = subprocess.run(["unshare", "-n", "true"], capture_output=True, timeout=10)
    return probe.returncode == 0


@pytest.mark.skipif(not _network_namespace_works(), reason="needs unshare -n (root or user namespaces)")
def test_a_mission_runs_in_a_network_namespace_with_loopback_only(tmp_path):
    """Drake's C++ side too: in a namespace with no route out, a run with a recording succeeds."""
    path = tmp_path / "offline.yaml"
    path.write_text(RUN_WITH_RECORDING)
    script = f"ip link set lo up && exec {sys.executable} -m diagrams.cli run {path} --out {tmp_path / 'out'}"
    result = subprocess.run(
        ["unshare", "-n", "sh", "-c", script],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(REPO)},
    )
    assert result.returncode == EXIT_OK, result.stderr
    assert (tmp_path / "out" / "recording.html").exists()


# ----- YAML: the safe, typed loader only -----------------------------------------------------------
UNSAFE_YAML = re.compile(
    r"yaml\.(unsafe_load|full_load|load_all|unsafe_load_all)\b|Loader\s*=\s*yaml\.(Loader|UnsafeLoader|FullLoader)"
    r"|yaml\.load\((?![^)]*Loader=_Yaml12Loader)"
)


def test_yaml_is_read_only_through_the_safe_typed_loader():
    uses = []
    for package in PACKAGES:
        for path in (REPO / package).rglob("*.py"):
            for n, line in enumerate(path.read_text().splitlines(), 1):
                if UNSAFE_YAML.search(line):
                    uses.append(f"{path.relative_to(REPO)}:{n}: {line.strip()}")
    assert uses == []
    assert issubclass(__import__("diagrams.scenario").scenario._Yaml12Loader, __import__("yaml").SafeLoader)


def test_the_unsafe_yaml_pattern_catches_what_it_is_for():
    assert UNSAFE_YAML.search("x = yaml.load(text, Loader=yaml.Loader)")
    assert UNSAFE_YAML.search("x = yaml.unsafe_load(text)")
    assert UNSAFE_YAML.search("x = yaml.load(text)")
    assert not UNSAFE_YAML.search("raw = yaml.load(text, Loader=_Yaml12Loader)")
    assert not UNSAFE_YAML.search("raw = yaml.safe_load(text)")


def test_a_python_tag_constructs_nothing(tmp_path, capsys):
    marker = tmp_path / "constructed"
    path = tmp_path / "evil.yaml"
    path.write_text(f"mission: uvms\ndescription: !!python/object/apply:os.system ['touch {marker}']\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "constructor" in capsys.readouterr().err
    assert not marker.exists()
