#!/usr/bin/env bash
# Packaging, end to end (ctest: package_deb, package_find_package):
#   deb   cpack -G DEB in the build tree; the .deb holds the tools in /usr/bin,
#         lfserve.service and its config; extracted into a scratch root, its own
#         lfbuild makes a model, its lfserve serves it, its lfload streams it.
#   find  cmake --install (component dev) into a scratch prefix; an outside
#         project (tests/packaging/consumer) finds lightfield::client with
#         find_package, builds, and fetches a model from lfserve.
# usage: package_test.sh deb|find BUILD_DIR SOURCE_DIR
set -euo pipefail
mode=$1 build=$(cd "$2" && pwd) src=$(cd "$3" && pwd)
T=$(mktemp -d /tmp/lf-package-test.XXXXXX)
server_pid=
cleanup() {
  if [ -n "$server_pid" ]; then kill "$server_pid" 2>/dev/null || true; wait "$server_pid" 2>/dev/null || true; fi
  rm -rf "$T"
}
trap cleanup EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

# Starts BIN_DIR/lfserve on a free loopback port serving $T/models; sets $port.
start_server() {
  local bin=$1
  shift
  "$bin/lfserve" "$@" --listen 127.0.0.1:0 --models "$T/models" --log-level warn >"$T/serve.out" 2>"$T/serve.err" &
  server_pid=$!
  for _ in $(seq 1 200); do
    port=$(sed -n 's/.*listening on 127\.0\.0\.1:\([0-9]*\).*/\1/p' "$T/serve.out" "$T/serve.err" | head -1)
    [ -n "$port" ] && return 0
    kill -0 "$server_pid" 2>/dev/null || fail "lfserve exited: $(cat "$T/serve.err")"
    sleep 0.05
  done
  fail "lfserve did not print its port"
}

make_model() {
  local bin=$1
  mkdir -p "$T/models"
  "$bin/lfbuild" spp --scene cube --level 1 --resolution 16 -o "$T/models/cube.lfm" --quiet \
    || fail "lfbuild of the package could not build a model"
}

case "$mode" in
deb)
  (cd "$T" && cpack -G DEB --config "$build/CPackConfig.cmake" -B "$T/pkg" >"$T/cpack.log" 2>&1) \
    || { cat "$T/cpack.log"; fail "cpack -G DEB failed"; }
  deb=$(ls "$T"/pkg/lightfield_*.deb 2>/dev/null | head -1)
  [ -n "$deb" ] || fail "no lightfield_*.deb in $T/pkg"
  echo "package: $(basename "$deb") ($(stat -c %s "$deb") bytes)"
  dpkg-deb --contents "$deb" >"$T/contents"
  viewer=
  [ -x "$build/client/lfview/lfview" ] && viewer=./usr/bin/lfview   # LF_BUILD_VIEWER=OFF builds none
  for f in ./usr/bin/lfserve ./usr/bin/lfbuild ./usr/bin/lftool ./usr/bin/lfload ./usr/bin/lftrace $viewer \
           ./lib/systemd/system/lfserve.service ./etc/lfserve/lfserve.toml ./var/lib/lfserve/models/; do
    grep -q " $f\$" "$T/contents" || grep -q " $f -> " "$T/contents" || fail "$f missing from the .deb"
  done
  depends=$(dpkg-deb --field "$deb" Depends)
  echo "Depends: $depends"
  for lib in libzstd1 libprotobuf libwebp; do
    grep -q "$lib" <<<"$depends" || fail "Depends lacks $lib (dpkg-shlibdeps)"
  done
  control=$(dpkg-deb --ctrl-tarfile "$deb" | tar -t)   # (captured: grep -q in a pipe would SIGPIPE tar)
  grep -qx './conffiles' <<<"$control" || fail "no conffiles in the control archive"
  [ "$(dpkg-deb --info "$deb" conffiles)" = /etc/lfserve/lfserve.toml ] || fail "conffiles does not list /etc/lfserve/lfserve.toml"
  unit=$(dpkg-deb --fsys-tarfile "$deb" | tar -xO ./lib/systemd/system/lfserve.service)
  for key in DynamicUser=yes ProtectSystem=strict ReadOnlyPaths=/var/lib/lfserve/models \
             "ExecStart=/usr/bin/lfserve --config /etc/lfserve/lfserve.toml"; do
    grep -q "^$key" <<<"$unit" || fail "lfserve.service lacks $key"
  done
  mkdir -p "$T/root"
  dpkg-deb -x "$deb" "$T/root"
  if command -v systemd-analyze >/dev/null; then
    # The unit as installed, its binary pointed into the scratch root: any
    # warning (an unknown key, a missing binary) fails the test.
    sed "s#/usr/bin/lfserve#$T/root/usr/bin/lfserve#" "$T/root/lib/systemd/system/lfserve.service" >"$T/lfserve.service"
    verify=$(systemd-analyze verify "$T/lfserve.service" 2>&1) || fail "systemd-analyze verify: $verify"
    [ -z "$verify" ] || fail "systemd-analyze verify warns: $verify"
  fi
  make_model "$T/root/usr/bin"
  # The packaged configuration, with the addresses and models directory overridden.
  start_server "$T/root/usr/bin" --config "$T/root/etc/lfserve/lfserve.toml" --metrics-listen 127.0.0.1:0
  out=$("$T/root/usr/bin/lfload" --connect "127.0.0.1:$port" --model cube --clients 2 --decode --duration 30 --json) \
    || fail "installed lfload did not stream the model: $out"
  grep -q '"errors": *0[,}]' <<<"$out" || fail "lfload reported errors: $out"
  echo "ok: the .deb's lfbuild, lfserve and lfload built, served and streamed a model"
  ;;
find)
  cmake --install "$build" --prefix "$T/prefix" --component dev >"$T/install.log" 2>&1 \
    || { cat "$T/install.log"; fail "cmake --install --component dev failed"; }
  [ -f "$T/prefix/lib/cmake/lightfield/lightfieldConfig.cmake" ] || fail "no lightfieldConfig.cmake installed"
  [ -f "$T/prefix/include/lightfield/client/lib/stream_client.h" ] || fail "stream_client.h not installed"
  cmake -S "$src/tests/packaging/consumer" -B "$T/consumer" -DCMAKE_PREFIX_PATH="$T/prefix" \
        -DCMAKE_BUILD_TYPE=Release >"$T/configure.log" 2>&1 \
    || { cat "$T/configure.log"; fail "find_package(lightfield) in an outside project failed"; }
  cmake --build "$T/consumer" -j 2 >"$T/build.log" 2>&1 || { cat "$T/build.log"; fail "the outside project did not build"; }
  make_model "$build/server"
  start_server "$build/server/lfserve"
  out=$("$T/consumer/lf_fetch" 127.0.0.1 "$port" cube) || fail "lf_fetch failed: $out"
  echo "$out"
  expected=$("$build/server/lftool" model info "$T/models/cube.lfm" --json | sed -n 's/.*"chunk_count": *\([0-9]*\).*/\1/p' | head -1)
  [ -n "$expected" ] || fail "lftool model info gave no chunk_count"
  grep -q "\"chunks\": $expected," <<<"$out" || fail "lf_fetch saw a different chunk count than the file's $expected"
  echo "ok: an outside project found lightfield::client and fetched all $expected chunks"
  ;;
*) echo "usage: package_test.sh deb|find BUILD_DIR SOURCE_DIR" >&2; exit 2 ;;
esac
