#!/usr/bin/env bash
# Make a TEST certificate authority and certificates for the mTLS example configurations.
#
#   deploy/certs/make-test-certs.sh OUTDIR
#
# OUTDIR receives:
#   ca.pem                    test CA (self-signed); its key ca.key stays in OUTDIR
#   router.pem router.key     router certificate, SAN IP:127.0.0.1 and DNS:localhost
#   <role>.pem <role>.key     client certificate with CN=<role>, for acquisition twin alerts recorder viewer
#   other-ca.pem              a second, unrelated CA
#   intruder.pem intruder.key client certificate (CN=acquisition) signed by the unrelated CA
#
# These are for tests and demonstrations only: short-lived, unprotected keys, no revocation.
# A production rig uses certificates issued and rotated by the operator's own PKI.
set -euo pipefail

if [[ $# -ne 1 ]]; then
    echo "usage: $0 OUTDIR" >&2
    exit 2
fi
out=$1
days=${CERT_DAYS:-30}
roles=(acquisition twin alerts recorder viewer)

mkdir -p "$out"
cd "$out"
umask 077

newkey() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

# make_ca NAME CN: self-signed CA NAME.pem with key NAME.key
make_ca() {
    newkey "$1.key"
    openssl req -x509 -new -key "$1.key" -sha256 -days "$days" -subj "/O=drill-twin test/CN=$2" \
        -addext "basicConstraints=critical,CA:TRUE" \
        -addext "keyUsage=critical,keyCertSign,cRLSign" \
        -out "$1.pem"
}

# sign NAME CN CA USAGE SAN: certificate NAME.pem (key NAME.key) for CN, signed by CA
sign() {
    local name=$1 cn=$2 ca=$3 usage=$4 san=$5
    newkey "$name.key"
    openssl req -new -key "$name.key" -subj "/O=drill-twin test/CN=$cn" -out "$name.csr"
    printf '%s\n' \
        "basicConstraints=critical,CA:FALSE" \
        "keyUsage=critical,digitalSignature,keyEncipherment" \
        "extendedKeyUsage=$usage" \
        "subjectAltName=$san" >"$name.ext"
    openssl x509 -req -in "$name.csr" -CA "$ca.pem" -CAkey "$ca.key" -CAcreateserial \
        -sha256 -days "$days" -extfile "$name.ext" -out "$name.pem" 2>/dev/null
    rm -f "$name.csr" "$name.ext"
}

make_ca ca "drill-twin test CA"
sign router router ca serverAuth "IP:127.0.0.1,DNS:localhost"
for role in "${roles[@]}"; do
    sign "$role" "$role" ca clientAuth "DNS:$role"
done
# An unrelated CA whose client claims the acquisition role: the router must refuse it.
make_ca other-ca "unrelated test CA"
sign intruder acquisition other-ca clientAuth "DNS:acquisition"
rm -f ./*.srl
chmod 644 ./*.pem
echo "test certificates written to $(pwd)"
