#!/usr/bin/env bash
# Makes what zenoh's TLS transport needs between the hosts of a farm: a certificate authority
# (DIR/ca.pem, its key DIR/ca.key) and, for each HOST, a key and a certificate it signed
# (DIR/HOST.key, DIR/HOST.pem) naming HOST, a DNS name or an IP address, as the other side
# will connect to it. An existing authority in DIR is reused, so hosts can be added later.
# Keep ca.key off the farm; hand each host ca.pem and its own pair (deploy/README.md).
#
#   deploy/make-certificates.sh DIR HOST...
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: $0 DIR HOST...   (HOST: the name or address others connect to)" >&2
  exit 2
fi
command -v openssl > /dev/null || { echo "$0: needs openssl (apt-get install openssl)" >&2; exit 2; }
dir=$1
shift
mkdir -p "$dir"
umask 077
if [ ! -f "$dir/ca.key" ]; then
  openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -days 825 \
    -subj "/CN=gaitfarm certificate authority" -keyout "$dir/ca.key" -out "$dir/ca.pem" 2> /dev/null
fi
for host in "$@"; do
  if [[ $host =~ ^[0-9.]+$ || $host == *:* ]]; then name="IP:$host"; else name="DNS:$host"; fi
  openssl req -newkey ec -pkeyopt ec_paramgen_curve:P-256 -nodes -subj "/CN=$host" \
    -keyout "$dir/$host.key" -out "$dir/$host.csr" 2> /dev/null
  openssl x509 -req -in "$dir/$host.csr" -CA "$dir/ca.pem" -CAkey "$dir/ca.key" -CAcreateserial -days 825 \
    -extfile <(printf 'subjectAltName=%s\nbasicConstraints=CA:FALSE\nkeyUsage=digitalSignature\nextendedKeyUsage=serverAuth,clientAuth\n' "$name") \
    -out "$dir/$host.pem" 2> /dev/null
  rm -f "$dir/$host.csr"
done
chmod 644 "$dir/ca.pem" "$dir"/*.pem
echo "certificates in $dir: ca.pem and, for $*, HOST.pem with HOST.key"
