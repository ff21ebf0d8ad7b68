"""`python -m service.tls DIR`: the TLS certificate of a Dask cluster, for the scheduler, the
workers and the service (docker-compose.yml's `certs` step; docs/campaign.md, "Deployment").

One self-signed key and certificate shared by every role, as distributed's own
`Security.temporary` makes in memory for the local cluster: each endpoint presents it and
accepts only peers that present it (mutual TLS), so only holders of the key join or use the
cluster. Written once: an existing set is kept (a restart must not lock running workers out).

    DIR/cluster.pem   the certificate (also the CA file: --tls-ca-file, PGT_TLS_CA_FILE)
    DIR/cluster.key   its private key, mode 0600 (--tls-key, PGT_TLS_KEY)
"""

from __future__ import annotations

import argparse
import datetime
import os
import sys
from pathlib import Path

CERT, KEY = "cluster.pem", "cluster.key"


def write_cluster_certificate(folder: Path, days: int = 3650) -> tuple[Path, Path]:
    """The certificate and key in `folder` (made unless both are there); returns their paths."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import rsa
    from cryptography.x509.oid import NameOID

    folder.mkdir(parents=True, exist_ok=True)
    cert_path, key_path = folder / CERT, folder / KEY
    if cert_path.exists() and key_path.exists():
        return cert_path, key_path
    key = rsa.generate_private_key(public_exponent=65537, key_size=2048)
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "pgt-study-cluster")])
    now = datetime.datetime.now(tz=datetime.timezone.utc)
    cert = (x509.CertificateBuilder().subject_name(name).issuer_name(name).public_key(key.public_key())
            .serial_number(x509.random_serial_number()).not_valid_before(now - datetime.timedelta(minutes=5))
            .not_valid_after(now + datetime.timedelta(days=days))
            .add_extension(x509.SubjectAlternativeName([x509.DNSName("pgt-study-cluster")]), critical=False)
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .sign(key, hashes.SHA256()))
    pem_key = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                serialization.NoEncryption())
    # the key is created 0600 from the start (never readable by others, not even briefly)
    fd = os.open(f"{key_path}.partial", os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(pem_key)
    os.replace(f"{key_path}.partial", key_path)
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    return cert_path, key_path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m service.tls", description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="where cluster.pem and cluster.key are written")
    parser.add_argument("--days", type=int, default=3650, help="validity (default %(default)s)")
    args = parser.parse_args(argv)
    cert, key = write_cluster_certificate(args.folder, args.days)
    print(f"{cert}\n{key}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
