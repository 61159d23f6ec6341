"""The certificates of a fleet's TLS listener (deploy/tls.py), checked by cryptography's own
X.509 path verifier (the rules rustls, under Zenoh, applies too), and the Zenoh settings made
of them (fabric/config.py)."""

from __future__ import annotations

import datetime
import ipaddress
import json
import os
import socket
import time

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


@pytest.fixture
def machine(monkeypatch):
    """This machine's names, as the socket module gives them, fixed for the test."""
    def names(hostname: str, fqdn: str) -> None:
        monkeypatch.setattr(tls.socket, "gethostname", lambda: hostname)
        monkeypatch.setattr(tls.socket, "getfqdn", lambda *_: fqdn)
    return names


@pytest.mark.parametrize("host", ["0.0.0.0", "::", "[::]"])
def test_each_wildcard_listen_address_is_named_by_the_machines_names(machine, host) -> None:
    machine("orchard-husky", "orchard-husky.farm.example.org")
    assert tls.subject_names(host) == ["orchard-husky", "orchard-husky.farm.example.org"]


@pytest.mark.parametrize("host", ["0.0.0.0", "::"])
def test_a_machine_name_given_twice_or_empty_is_named_once(machine, host) -> None:
    machine("husky", "husky")
    assert tls.subject_names(host) == ["husky"]
    machine("", "husky.example.org")
    assert tls.subject_names(host) == ["husky.example.org"]


@pytest.mark.parametrize(("host", "names"), [
    ("127.0.0.1", ["127.0.0.1"]), ("[::1]", ["::1"]), ("::1", ["::1"]),
    ("0.0.0.1", ["0.0.0.1"]), ("fleet.example.org", ["fleet.example.org"])])
def test_any_other_listen_host_is_named_as_it_is(machine, host, names) -> None:
    machine("husky", "husky.example.org")
    assert tls.subject_names(host) == names


def test_a_wildcard_listens_certificate_names_the_machine_and_no_address(machine,
                                                                         tmp_path) -> None:
    machine("husky", "husky.example.org")
    made = tls.generate(tmp_path, ["0.0.0.0", "192.168.1.7", "husky"])
    names = _load(made.router.certificate).extensions.get_extension_for_class(
        x509.SubjectAlternativeName).value
    assert names.get_values_for_type(x509.DNSName) == ["husky", "husky.example.org"]
    assert names.get_values_for_type(x509.IPAddress) == [ipaddress.ip_address("192.168.1.7")]


def test_a_router_with_no_name_to_certify_is_refused(machine, tmp_path) -> None:
    machine("", "")
    with pytest.raises(tls.TlsSetupError,
                       match=r"^the router's certificate needs a host name or address$"):
        tls.generate(tmp_path, ["0.0.0.0"])


def _extension(certificate: x509.Certificate, kind):
    return certificate.extensions.get_extension_for_class(kind)


def _common_name(name: x509.Name) -> str:
    return name.get_attributes_for_oid(x509.NameOID.COMMON_NAME)[0].value


def test_a_generated_directory_holds_the_five_files_by_their_names(tmp_path,
                                                                   strict_umask) -> None:
    made = tls.generate(tmp_path / "tls", ["127.0.0.1"])
    directory = tmp_path / "tls"
    for public in ("ca.pem", "router.pem", "client.pem"):  # public, whatever the umask
        assert (directory / public).stat().st_mode & 0o777 == 0o644
    assert sorted(p.name for p in directory.iterdir()) == [
        "ca.pem", "client.key", "client.pem", "router.key", "router.pem"]
    assert made.router.certificate == directory / "router.pem"
    assert made.router.private_key == directory / "router.key"
    assert made.client.certificate == directory / "client.pem"
    assert made.client.private_key == directory / "client.key"
    assert made.router.ca == made.client.ca == directory / "ca.pem"


def test_the_ca_signs_certificates_and_nothing_below_the_fleets(made) -> None:
    ca = _load(made.router.ca)
    assert _common_name(ca.subject) == _common_name(ca.issuer) == "orchard fleet CA"
    constraints = _extension(ca, x509.BasicConstraints)
    assert constraints.critical and constraints.value.ca and constraints.value.path_length == 0
    usage = _extension(ca, x509.KeyUsage)
    assert usage.critical
    assert (usage.value.digital_signature, usage.value.key_cert_sign, usage.value.crl_sign) == (
        True, True, True)
    assert not any((usage.value.content_commitment, usage.value.key_encipherment,
                    usage.value.data_encipherment, usage.value.key_agreement))


@pytest.mark.parametrize(("side", "name", "purpose"), [
    ("router", "orchard router", x509.ExtendedKeyUsageOID.SERVER_AUTH),
    ("client", "orchard client", x509.ExtendedKeyUsageOID.CLIENT_AUTH)])
def test_the_router_and_client_certificates_only_sign_and_only_for_their_side(
        made, side, name, purpose) -> None:
    certificate = _load(getattr(made, side).certificate)
    assert _common_name(certificate.subject) == name
    assert _common_name(certificate.issuer) == "orchard fleet CA"
    constraints = _extension(certificate, x509.BasicConstraints)
    assert constraints.critical and not constraints.value.ca
    usage = _extension(certificate, x509.KeyUsage)
    assert usage.critical and usage.value.digital_signature
    assert not any((usage.value.content_commitment, usage.value.key_encipherment,
                    usage.value.data_encipherment, usage.value.key_agreement,
                    usage.value.key_cert_sign, usage.value.crl_sign))
    assert list(_extension(certificate, x509.ExtendedKeyUsage).value) == [purpose]


def test_certificates_are_valid_from_a_day_ago_for_thirty_days_whatever_the_local_zone(
        monkeypatch, tmp_path) -> None:
    monkeypatch.setenv("TZ", "Etc/GMT-9")  # nine hours east of UTC
    time.tzset()
    try:
        now = datetime.datetime.now(datetime.UTC)
        made = tls.generate(tmp_path, ["127.0.0.1"])
    finally:
        monkeypatch.undo()
        time.tzset()
    for path in (made.router.ca, made.router.certificate, made.client.certificate):
        certificate = _load(path)
        day, minute = datetime.timedelta(days=1), datetime.timedelta(minutes=1)
        assert abs(certificate.not_valid_before_utc - (now - day)) < minute
        assert abs(certificate.not_valid_after_utc - (now + 30 * day)) < minute


def test_an_empty_tls_dir_names_every_file_it_lacks(tmp_path) -> None:
    with pytest.raises(tls.TlsSetupError) as caught:
        tls.given(tmp_path)
    files = ", ".join(str(tmp_path / n) for n in
                      ("ca.pem", "client.key", "client.pem", "router.key", "router.pem"))
    assert str(caught.value) == (f"--tls-dir {tmp_path}: missing {files} (expected ca.pem, "
                                 "router.pem, router.key, client.pem, client.key)")


def test_a_router_name_in_capitals_is_kept_whole(machine) -> None:
    assert tls.subject_names("XENIA-PC") == ["XENIA-PC"]


@pytest.fixture
def strict_umask():
    """A user whose umask hides new files from everyone else."""
    previous = os.umask(0o077)
    yield
    os.umask(previous)


def test_the_clients_files_are_copied_with_the_key_private(made, tmp_path,
                                                          strict_umask) -> None:
    copied = tls.copy_client(made, tmp_path / "bundle")
    directory = tmp_path / "bundle"
    assert copied.ca == directory / "ca.pem"
    assert copied.certificate == directory / "client.pem"
    assert copied.private_key == directory / "client.key"
    assert copied.ca.read_bytes() == made.client.ca.read_bytes()
    assert copied.certificate.read_bytes() == made.client.certificate.read_bytes()
    assert copied.private_key.read_bytes() == made.client.private_key.read_bytes()
    assert copied.ca.stat().st_mode & 0o777 == 0o644
    assert copied.certificate.stat().st_mode & 0o777 == 0o644
    assert copied.private_key.stat().st_mode & 0o777 == 0o600
    assert directory.stat().st_mode & 0o777 == 0o700
    assert sorted(p.name for p in directory.iterdir()) == ["ca.pem", "client.key", "client.pem"]
