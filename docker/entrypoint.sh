#!/bin/sh
# The image's ENTRYPOINT (installed as /usr/local/bin/taskspace-entrypoint): runs its arguments,
# the image's CMD or a compose service's command, with `exec`, so that the command is PID 1
# and gets `docker stop`'s SIGTERM itself.
#
# Started as a non-root user (the image's USER taskspace, or `--user`/compose `user:` with a
# non-zero uid): runs the command as that user, unchanged.
#
# Started as root (the compose file's demo service): runs the command as the owner of the
# report folder, $TASKSPACE_OUT (default /out, where compose mounts the host's ./out), so that
# the files it writes there belong to whoever owns ./out on the host: `mkdir -p out` as uid 1000
# gives files owned by 1000, as root files owned by root. The switch is util-linux's `setpriv`
# (in every Debian image), with the supplementary groups cleared and no_new_privs set. If the
# folder is root's, the command stays root (the caller is root, or the engine created ./out
# because it did not exist: then this says so).
set -eu

out=${TASKSPACE_OUT:-/out}
me() { echo "taskspace-entrypoint: $*" >&2; }

[ "$#" -gt 0 ] || { me "no command to run"; exit 2; }
[ "$(id -u)" = 0 ] || exec "$@"
if [ ! -d "$out" ]; then
    me "$out does not exist; running as root"
    exec "$@"
fi
uid=$(stat -c %u "$out")
gid=$(stat -c %g "$out")
if [ "$uid" = 0 ]; then
    me "$out belongs to root, so $1 runs as root. If ./out should be yours, the engine" \
        "created it (it did not exist): remove it, 'mkdir -p out' as yourself, run again."
    exec "$@"
fi
as_owner="setpriv --reuid=$uid --regid=$gid --clear-groups --no-new-privs --"   # numeric ids: safe to split
if ! $as_owner test -w "$out"; then
    me "$out (./out on the host) belongs to uid $uid, gid $gid, who cannot write it" \
        "(mode $(stat -c %A "$out")): 'chmod u+rwx out' on the host and run again."
    exit 1
fi
exec $as_owner "$@"
