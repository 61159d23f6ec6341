"""The certificates of a fleet's TLS listener (deploy/tls.py), checked by cryptography's own
X.509 path verifier (the rules rustls, under Zenoh, applies too), and the Zenoh settings made
of them (fabric/config.py)."""

from __future__ import annotations

import datetime
import ipaddress
import json
import socket

import pytest
from cryptography import x509
from cryptography.x509 import verification

from deploy import tls
from fabric.config import ROUTER_CONFIG, zenoh_config
from fabric.credentials import Credentials
from fabric.endpoint import endpoint_host


def _load(path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def _verifier(ca: x509.Certificate) -> verification.PolicyBuilder:
    now = datetime.datetime.now(datetime.UTC)
    return verification.PolicyBuilder().store(verification.Store([ca])).time(now)


@pytest.fixture(scope="module")
def made(tmp_path_factory) -> tls.FleetTls:
    return tls.generate(tmp_path_factory.mktemp("tls"), ["127.0.0.1", "fleet.example.org"])


def test_the_routers_certificate_is_the_cas_for_each_listen_name(made) -> None:
    ca = _load(made.router.ca)
    for name in (verification.IPAddress(ipaddress.ip_address("127.0.0.1")),
                 verification.DNSName("fleet.example.org")):
        chain = _verifier(ca).build_server_verifier(name).verify(
            _load(made.router.certificate), [])
        assert chain[-1] == ca


def test_the_routers_certificate_names_nothing_else(made) -> None:
    verifier = _verifier(_load(made.router.ca)).build_server_verifier(
        verification.DNSName("elsewhere.example.org"))
    with pytest.raises(verification.VerificationError):
        verifier.verify(_load(made.router.certificate), [])


def test_the_client_certificate_is_the_cas_and_for_clients_only(made) -> None:
    ca = _load(made.client.ca)
    verified = _verifier(ca).build_client_verifier().verify(_load(made.client.certificate), [])
    assert verified.chain[-1] == ca
    server = _verifier(ca).build_server_verifier(
        verification.IPAddress(ipaddress.ip_address("127.0.0.1")))
    with pytest.raises(verification.VerificationError):  # it has no name, nor serverAuth
        server.verify(_load(made.client.certificate), [])


def test_another_starts_ca_does_not_vouch_for_these(made, tmp_path) -> None:
    other = tls.generate(tmp_path, ["127.0.0.1"])
    with pytest.raises(verification.VerificationError):
        _verifier(_load(other.client.ca)).build_client_verifier().verify(
            _load(made.client.certificate), [])


def test_keys_are_private_and_certificates_public(made) -> None:
    for side in (made.router, made.client):
        assert side.private_key.stat().st_mode & 0o777 == 0o600
        assert side.certificate.stat().st_mode & 0o777 == 0o644
    assert made.router.ca.parent.stat().st_mode & 0o777 == 0o700


def test_a_wildcard_listen_is_named_by_this_machines_names() -> None:
    assert tls.subject_names("0.0.0.0")[0] == socket.gethostname()
    assert tls.subject_names("[::1]") == ["::1"]
    assert endpoint_host("tls/[::1]:7450") == "[::1]"
    assert endpoint_host("tls/fleet.example.org:7450") == "fleet.example.org"


def test_a_tls_dir_missing_a_file_is_named(made, tmp_path) -> None:
    for name in ("ca.pem", "router.pem", "router.key", "client.pem"):
        (tmp_path / name).write_bytes((made.router.ca.parent / name).read_bytes())
    with pytest.raises(tls.TlsSetupError, match=r"client\.key"):
        tls.given(tmp_path)
    (tmp_path / "client.key").write_bytes(made.client.private_key.read_bytes())
    assert tls.given(tmp_path).router.private_key == tmp_path / "router.key"


def test_zenoh_is_told_mutual_tls_with_these_files(made) -> None:
    router = json.loads(zenoh_config(ROUTER_CONFIG, tls=made.router).get_json(
        "transport/link/tls"))
    assert router["enable_mtls"] and router["root_ca_certificate"] == str(made.router.ca)
    assert router["listen_private_key"] == str(made.router.private_key)
    client = json.loads(zenoh_config(credentials=Credentials("cli", "pw", made.client))
                        .get_json("transport/link/tls"))
    assert client["enable_mtls"] and client["verify_name_on_connect"]
    assert client["connect_certificate"] == str(made.client.certificate)
