#!/usr/bin/env bash
# Makes the telemetry link's test CA and the shore router's certificate with the openssl CLI.
#
#   config/zenoh/make-certs.sh OUTDIR SHORE_NAME [SHORE_NAME...]
#
# SHORE_NAME: each DNS name or IP address the vehicle uses to reach the shore router (they go
# into the certificate's subjectAltName, which the vehicle checks). Writes into OUTDIR:
#   ca.pem, ca.key          the CA (keep ca.key offline; copy ca.pem to every vehicle)
#   server.pem, server.key  the router's certificate and key (for /etc/zenoh/tls/)
#   NAME.pem, NAME.key      a client certificate with common name NAME for each NAME in
#                           CLIENTS (default "umv1 shore"): the identities the router's ACL uses
# Re-running keeps an existing CA and makes new server and client certificates.
# The certificates are ECDSA P-256, valid for DAYS days (default 825).
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: $0 OUTDIR SHORE_NAME [SHORE_NAME...]" >&2
  exit 2
fi
out=$1
shift
days=${DAYS:-825}
mkdir -p "$out"
cd "$out"
umask 077

san=""
for n in "$@"; do
  if [[ $n =~ ^[0-9.]+$ || $n == *:* ]]; then
    san+="${san:+,}IP:$n"
  else
    san+="${san:+,}DNS:$n"
  fi
done

key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1"; }

if [ ! -e ca.key ]; then
  key ca.key
  openssl req -x509 -new -key ca.key -sha256 -days "$days" -subj "/CN=attituded link CA" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
    -out ca.pem
fi

sign() { # name cn extensions
  key "$1.key"
  openssl req -new -key "$1.key" -subj "/CN=$2" -out "$1.csr"
  openssl x509 -req -in "$1.csr" -CA ca.pem -CAkey ca.key -CAcreateserial -sha256 \
    -days "$days" -extfile <(printf '%s\n' "$3") -out "$1.pem"
  rm -f "$1.csr"
}

sign server "$1" "subjectAltName=$san
basicConstraints=CA:FALSE
keyUsage=critical,digitalSignature
extendedKeyUsage=serverAuth"

clients=${CLIENTS-umv1 shore}
for c in $clients; do
  sign "$c" "$c" "basicConstraints=CA:FALSE
keyUsage=critical,digitalSignature
extendedKeyUsage=clientAuth"
done
chmod 644 ./*.pem
echo "wrote in $(pwd): ca, server${clients:+, $clients} (.pem certificate, .key private key)" >&2
