#!/usr/bin/env bash
# Make everything the secure mode needs, in OUT_DIR (default ./graspbo-tls):
#   a CA (ca.pem, ca.key), the router's certificate (router.pem, router.key) naming
#   ROUTER_NAME and any extra subjectAltNames, random passwords for the "worker" and
#   "optimizer" users (users.txt, the router's dictionary), and the three Zenoh configs of
#   deploy/secure/ with these paths and passwords filled in.
#
#   deploy/secure/make-secrets.sh OUT_DIR ROUTER_NAME [SAN ...]
#   deploy/secure/make-secrets.sh /tmp/graspbo-tls router.example.org IP:192.0.2.10
#
# Then copy to each host only what it needs (deploy/README.md, "Secure mode"), and keep
# ca.key off the hosts. Needs openssl (1.1.1 or 3.x). Never commit OUT_DIR.
set -euo pipefail

if [[ $# -lt 2 ]]; then
    echo "usage: $0 OUT_DIR ROUTER_NAME [SAN ...]   (SAN like DNS:name or IP:address)" >&2
    exit 2
fi
out=$1
router=$2
shift 2
here=$(cd "$(dirname "$0")" && pwd)
days=${GRASPBO_CERT_DAYS:-825}
installed=${GRASPBO_TLS_DIR:-$out}  # where the files will live on the hosts

mkdir -p "$out"
chmod 700 "$out"
umask 077

# The CA: self-signed, allowed to sign certificates only.
openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes \
    -keyout "$out/ca.key" -out "$out/ca.pem" -days "$days" -subj "/CN=graspbo CA" \
    -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
    2>/dev/null

# The router: a server certificate whose subjectAltName holds every name clients connect to.
san="DNS:$router"
for extra in "$@"; do san="$san,$extra"; done
openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes \
    -keyout "$out/router.key" -out "$out/router.csr" -subj "/CN=$router" 2>/dev/null
printf 'subjectAltName=%s\nbasicConstraints=critical,CA:FALSE\nkeyUsage=critical,digitalSignature\nextendedKeyUsage=serverAuth\n' \
    "$san" > "$out/router.ext"
openssl x509 -req -in "$out/router.csr" -CA "$out/ca.pem" -CAkey "$out/ca.key" \
    -CAcreateserial -out "$out/router.pem" -days "$days" -extfile "$out/router.ext" 2>/dev/null
rm -f "$out/router.csr" "$out/router.ext" "$out/ca.srl"
openssl verify -CAfile "$out/ca.pem" "$out/router.pem" >/dev/null

# Users: one password each, known to the router (users.txt) and to that user's config.
worker_pw=$(openssl rand -hex 24)
optimizer_pw=$(openssl rand -hex 24)
printf 'worker:%s\noptimizer:%s\n' "$worker_pw" "$optimizer_pw" > "$out/users.txt"

for role in router worker optimizer; do
    sed -e "s|/etc/graspbo/tls/|$installed/|g" \
        -e "s|CHANGE-ME-worker-password|$worker_pw|" \
        -e "s|CHANGE-ME-optimizer-password|$optimizer_pw|" \
        "$here/$role.json5" > "$out/$role.json5"
done
chmod 644 "$out/ca.pem" "$out/router.pem"
echo "wrote $out: ca.pem ca.key router.pem router.key users.txt router.json5 worker.json5 optimizer.json5"
