#!/usr/bin/env bash
# Checks a built Debian package (default: the one scripts/deb.sh made for this machine):
# its files, its conffile, lintian (when installed) with no errors, and `attituded --version`
# run from the package unpacked into a scratch root (run under qemu-aarch64 for an arm64 one
# when qemu-user is installed). Prints `dpkg-deb --contents`.
set -euo pipefail
cd "$(dirname "$0")/.."
deb="${1:-$(ls -t target/debian/attituded_*_"$(dpkg --print-architecture)".deb | head -1)}"
echo "== $deb"
dpkg-deb --info "$deb" | sed -n '/Package:/,$p'
contents=$(dpkg-deb --contents "$deb")
echo "$contents"
for f in ./usr/bin/attituded ./etc/attituded/attituded.toml \
    ./usr/lib/systemd/system/attituded.service ./usr/lib/sysusers.d/attituded.conf \
    ./usr/lib/tmpfiles.d/attituded.conf ./usr/share/doc/attituded/examples/99-attituded.rules \
    ./usr/share/doc/attituded/examples/zenoh/vehicle-link.json5 ./usr/share/doc/attituded/copyright \
    ./usr/share/doc/attituded/README.md; do
    # The unit may be under /lib on older cargo-deb layouts.
    alt=${f/.\/usr\/lib\/systemd/.\/lib\/systemd}
    grep -qE " (${f}|${alt})\$" <<<"$contents" || { echo "missing from the package: $f"; exit 1; }
done
conffiles=$(dpkg-deb --ctrl-tarfile "$deb" | tar -xO ./conffiles)
dpkg-deb --ctrl-tarfile "$deb" | tar -xO ./postinst | grep -q '^    systemd-sysusers attituded.conf$' \
    || { echo "the postinst does not create the service user"; exit 1; }
grep -qx /etc/attituded/attituded.toml <<<"$conffiles" || { echo "not a conffile: /etc/attituded/attituded.toml"; exit 1; }
root=$(mktemp -d)
trap 'rm -rf "$root"' EXIT
dpkg-deb -x "$deb" "$root"
unit="$root/usr/lib/systemd/system/attituded.service"
[ -f "$unit" ] || unit="$root/lib/systemd/system/attituded.service"
grep -q '^ExecStart=/usr/bin/attituded run --config /etc/attituded/attituded.toml$' "$unit" \
    || { echo "the packaged unit does not start /usr/bin/attituded"; exit 1; }
arch=$(dpkg-deb --field "$deb" Architecture)
if [ "$arch" = "$(dpkg --print-architecture)" ]; then
    "$root/usr/bin/attituded" --version
elif [ "$arch" = arm64 ] && command -v qemu-aarch64 >/dev/null; then
    qemu-aarch64 -L /usr/aarch64-linux-gnu "$root/usr/bin/attituded" --version
else
    echo "($arch binary: not run here)"
fi
if command -v lintian >/dev/null; then
    # Errors fail the check; warnings are printed for the record.
    lintian --fail-on error --tag-display-limit 0 "$deb"
else
    echo "(lintian not installed: apt-get install lintian)"
fi
echo "package ok: $deb"
