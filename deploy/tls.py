"""The certificates of a fleet's TLS listener: a CA made at every fleet start, or the user's own.

`orchard up --listen tls/HOST:PORT` opens the router's LAN endpoint with mutual TLS: the router
shows a certificate for HOST signed by the fleet's CA, and accepts only a client that shows a
certificate signed by the same CA (and then, as on loopback, the user and password of a fleet
user). Made per start, the CA's private key never reaches a disk: it signs the router's and the
remote client's certificates in memory and is dropped, so a certificate of an earlier start, or
one made by anyone else, is refused. `--tls-dir DIR` takes a CA and certificates of your own
(ca.pem, router.pem, router.key, client.pem, client.key) instead.

Every private key is written 0600 (fabric/credentials.py's write_private) and never logged; the
certificates are public and 0644.
"""

from __future__ import annotations

import datetime
import ipaddress
import shutil
import socket
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from fabric.credentials import TlsFiles, private_dir, write_private

CA_FILE = "ca.pem"
ROUTER = "router"
CLIENT = "client"
CLIENT_NAME = "orchard-client"  # a name for verifiers that want one; the router checks the CA
# A fleet start's certificates outlive no fleet; a day's margin covers clocks a little apart
VALID_DAYS = 30
CLOCK_SKEW = datetime.timedelta(days=1)
PUBLIC_FILE = 0o644


class TlsSetupError(ValueError):
    """A TLS directory given by path that lacks a file, or a listen host a certificate cannot
    name."""


@dataclass(frozen=True)
class FleetTls:
    """The router's side and the remote client's side of one fleet's TLS listener."""

    router: TlsFiles
    client: TlsFiles


def generate(directory: Path, hosts: Sequence[str]) -> FleetTls:
    """A fresh CA, and certificates signed by it for the router (named by each of `hosts`, and
    this machine's names for a wildcard) and for a remote client, written to `directory`
    (0700)."""
    directory = private_dir(directory)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = _name("orchard fleet CA")
    ca = _sign(_builder(ca_name, ca_name, ca_key.public_key())
               .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
               .add_extension(_key_usage(sign_certificates=True), critical=True)
               .add_extension(x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()),
                              critical=False), ca_key)
    _write_public(directory / CA_FILE, ca)
    router = _issue(directory, ROUTER, ca, ca_key, ExtendedKeyUsageOID.SERVER_AUTH,
                    x509.SubjectAlternativeName(_general_names(
                        dict.fromkeys(n for h in hosts for n in subject_names(h)))))
    client = _issue(directory, CLIENT, ca, ca_key, ExtendedKeyUsageOID.CLIENT_AUTH,
                    x509.SubjectAlternativeName([x509.DNSName(CLIENT_NAME)]))
    return FleetTls(router=router, client=client)


def given(directory: Path) -> FleetTls:
    """The user's own CA and certificates in `directory`; TlsSetupError naming what is missing."""
    tls = FleetTls(router=_files(directory, ROUTER), client=client_files(directory))
    missing = [str(p) for side in (tls.router, tls.client)
               for p in (side.ca, side.certificate, side.private_key) if not p.is_file()]
    if missing:
        raise TlsSetupError(f"--tls-dir {directory}: missing {', '.join(sorted(set(missing)))} "
                            f"(expected {CA_FILE}, {ROUTER}.pem, {ROUTER}.key, {CLIENT}.pem, "
                            f"{CLIENT}.key)")
    return tls


def copy_client(tls: FleetTls, directory: Path) -> TlsFiles:
    """The remote client's files, copied into `directory` (the access bundle a ground station
    takes): the CA's certificate, the client's certificate, and its key 0600."""
    directory = private_dir(directory)
    copied = client_files(directory)
    shutil.copyfile(tls.client.ca, copied.ca)
    shutil.copyfile(tls.client.certificate, copied.certificate)
    for public in (copied.ca, copied.certificate):
        public.chmod(PUBLIC_FILE)
    write_private(copied.private_key, tls.client.private_key.read_text())
    return copied


def subject_names(host: str) -> list[str]:
    """The names the router's certificate carries: `host`, or for a wildcard listen (0.0.0.0,
    ::) this machine's host name and fully qualified name, which remote clients connect to."""
    bare = host.strip("[]")
    if bare in ("0.0.0.0", "::"):
        names = [socket.gethostname(), socket.getfqdn()]
        return list(dict.fromkeys(n for n in names if n))
    return [bare]


def _issue(directory: Path, stem: str, ca: x509.Certificate, ca_key: ec.EllipticCurvePrivateKey,
           usage: x509.ObjectIdentifier, names: x509.SubjectAlternativeName) -> TlsFiles:
    key = ec.generate_private_key(ec.SECP256R1())
    builder = (_builder(_name(f"orchard {stem}"), ca.subject, key.public_key())
               .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
               .add_extension(_key_usage(sign_certificates=False), critical=True)
               .add_extension(x509.ExtendedKeyUsage([usage]), critical=False)
               .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(
                   ca_key.public_key()), critical=False)
               .add_extension(names, critical=False))
    files = _files(directory, stem)
    _write_public(files.certificate, _sign(builder, ca_key))
    write_private(files.private_key, key.private_bytes(
        serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption()).decode())
    return files


def client_files(directory: Path) -> TlsFiles:
    """Where a remote client's certificate, key and the CA's certificate are in `directory`."""
    return _files(directory, CLIENT)


def _files(directory: Path, stem: str) -> TlsFiles:
    return TlsFiles(ca=directory / CA_FILE, certificate=directory / f"{stem}.pem",
                    private_key=directory / f"{stem}.key")


def _builder(subject: x509.Name, issuer: x509.Name,
             public_key: ec.EllipticCurvePublicKey) -> x509.CertificateBuilder:
    now = datetime.datetime.now(datetime.UTC)
    return (x509.CertificateBuilder().subject_name(subject).issuer_name(issuer)
            .public_key(public_key).serial_number(x509.random_serial_number())
            .not_valid_before(now - CLOCK_SKEW)
            .not_valid_after(now + datetime.timedelta(days=VALID_DAYS)))


def _sign(builder: x509.CertificateBuilder,
          key: ec.EllipticCurvePrivateKey) -> x509.Certificate:
    return builder.sign(key, hashes.SHA256())


def _name(common_name: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def _key_usage(*, sign_certificates: bool) -> x509.KeyUsage:
    return x509.KeyUsage(digital_signature=True, content_commitment=False,
                         key_encipherment=False, data_encipherment=False, key_agreement=False,
                         key_cert_sign=sign_certificates, crl_sign=sign_certificates,
                         encipher_only=False, decipher_only=False)


def _general_names(names: Iterable[str]) -> list[x509.GeneralName]:
    general: list[x509.GeneralName] = []
    for name in names:
        try:
            general.append(x509.IPAddress(ipaddress.ip_address(name)))
        except ValueError:
            general.append(x509.DNSName(name))
    if not general:
        raise TlsSetupError("the router's certificate needs a host name or address")
    return general


def _write_public(path: Path, certificate: x509.Certificate) -> None:
    path.write_bytes(certificate.public_bytes(serialization.Encoding.PEM))
    path.chmod(PUBLIC_FILE)
