# shellcheck shell=bash
# A private single-node Slurm for tests/farm_tests.sh (sourced, not run):
# munged, slurmctld and slurmd on 127.0.0.1, everything (key, sockets,
# configuration, state, spool, logs, pid files) under $FARM_DIR, free ports.
# No systemd, no cgroups (proctrack/linuxproc, task/none), no accounting
# daemon.  cluster_start returns 1 with CLUSTER_WHY set (the daemon and its
# log tail) when Slurm cannot run here; cluster_stop stops exactly the
# daemons it started (by the pids it recorded) and reports any process of
# this cluster still alive.

CLUSTER_PIDS=()   # "name:pid" of the daemons started here
CLUSTER_WHY=""      # why cluster_start failed (read by the test)
export CLUSTER_WHY

# TCP ports something listens on (hex in /proc/net/tcp*, state 0A)
listening_ports() {
    local local_addr st
    cat /proc/net/tcp /proc/net/tcp6 2>/dev/null | while read -r _ local_addr _ st _; do
        [ "$st" = 0A ] && echo $((16#${local_addr##*:}))
    done
}
# COUNT consecutive free ports from a random base in 20000..59999
free_ports() {
    local used base try p ok
    used=" $(listening_ports | tr '\n' ' ') "
    for ((try = 0; try < 50; try++)); do
        base=$((20000 + (RANDOM * 32768 + RANDOM) % 40000)) ok=1
        for ((p = base; p < base + $1; p++)); do [[ $used == *" $p "* ]] && ok=0; done
        [ "$ok" = 1 ] && { seq "$base" $((base + $1 - 1)); return 0; }
    done
    return 1
}

log_tail() { # NAME FILE...
    local f
    for f in "${@:2}"; do [ -s "$f" ] && { echo "--- $1: last lines of $f"; tail -n 10 "$f"; }; done
}

# start NAME LOG command...: runs a daemon in the foreground mode, in the background
start_daemon() {
    local name=$1 log=$2; shift 2
    "$@" > "$log" 2>&1 < /dev/null &
    CLUSTER_PIDS+=("$name:$!")
}
daemon_alive() { # NAME
    local e
    for e in "${CLUSTER_PIDS[@]}"; do
        [ "${e%%:*}" = "$1" ] && kill -0 "${e#*:}" 2>/dev/null && return 0
    done
    return 1
}
daemon_pid() { # NAME
    local e
    for e in "${CLUSTER_PIDS[@]}"; do [ "${e%%:*}" = "$1" ] && echo "${e#*:}"; done
}
# wait_for SECONDS DAEMON command...: until the command succeeds, while the
# daemon lives; WAIT_WHY says what went wrong
wait_for() {
    local end=$((SECONDS + $1)) daemon=$2 rc; shift 2
    while [ $SECONDS -lt $end ]; do
        "$@" >/dev/null 2>&1 && return 0
        if ! daemon_alive "$daemon"; then
            wait "$(daemon_pid "$daemon")" 2>/dev/null; rc=$?
            WAIT_WHY="exited with status $rc"
            return 1
        fi
        sleep 0.5
    done
    WAIT_WHY="is running but did not get there within $1 s"
    return 1
}

cluster_why() { # DAEMON WHAT LOG...
    CLUSTER_WHY="$1 ${WAIT_WHY:-failed} ($2)"$'\n'"$(log_tail "$1" "${@:3}")"
    return 1
}

munge_works() { munge -n -S "$FARM_DIR/run/munge.socket" | unmunge -S "$FARM_DIR/run/munge.socket"; }
node_idle() { [ "$(sinfo -h -n localhost -o %T 2>/dev/null)" = idle ]; }

write_slurm_conf() { # CTLDPORT SLURMDPORT
    local hw
    # the node as slurmd sees it (CPUs, sockets, cores, threads, memory), so it is not drained
    hw=$(slurmd -C 2>/dev/null | awk '/^NodeName=/ {$1 = ""; print}' | sed 's/^ //')
    [ -n "$hw" ] || hw="CPUs=$(nproc) RealMemory=$(awk '/MemTotal/ {print int($2 / 1024)}' /proc/meminfo)"
    cat > "$SLURM_CONF" <<EOF
# written by tests/farm_cluster.sh for one test run
ClusterName=cdfarm
SlurmctldHost=localhost(127.0.0.1)
SlurmctldPort=$1
SlurmdPort=$2
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$FARM_DIR/run/munge.socket
CredType=cred/munge
StateSaveLocation=$FARM_DIR/state
SlurmdSpoolDir=$FARM_DIR/spool
SlurmctldPidFile=$FARM_DIR/run/slurmctld.pid
SlurmdPidFile=$FARM_DIR/run/slurmd.pid
SlurmctldLogFile=$FARM_DIR/log/slurmctld.log
SlurmdLogFile=$FARM_DIR/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
MailProg=/bin/true
ReturnToService=2
SlurmdParameters=config_overrides
# no SchedulerParameters=kill_invalid_depend: submit.sh's per-job --kill-on-invalid-dep must do it
NodeName=localhost NodeAddr=127.0.0.1 NodeHostname=localhost $hw State=UNKNOWN
PartitionName=farm Nodes=localhost Default=YES MaxTime=INFINITE State=UP
EOF
}

cluster_start() {
    local d ports
    for d in etc run log state spool; do mkdir -m 755 "$FARM_DIR/$d" || return 1; done
    mkdir -m 700 "$FARM_DIR/munge" || return 1
    export SLURM_CONF="$FARM_DIR/etc/slurm.conf"
    if command -v mungekey >/dev/null 2>&1; then
        mungekey --create --keyfile="$FARM_DIR/munge/munge.key" >/dev/null 2>&1
    else
        dd if=/dev/urandom of="$FARM_DIR/munge/munge.key" bs=1024 count=1 2>/dev/null
    fi
    if [ ! -s "$FARM_DIR/munge/munge.key" ] || ! chmod 600 "$FARM_DIR/munge/munge.key"; then
        CLUSTER_WHY="munge: could not create the key $FARM_DIR/munge/munge.key"
        return 1
    fi
    start_daemon munged "$FARM_DIR/log/munged.log" munged -F --socket="$FARM_DIR/run/munge.socket" \
        --key-file="$FARM_DIR/munge/munge.key" --pid-file="$FARM_DIR/run/munged.pid" \
        --seed-file="$FARM_DIR/munge/munged.seed" --log-file="$FARM_DIR/log/munged.log"
    wait_for 15 munged munge_works ||
        { cluster_why munged "waiting for it to encode a credential" "$FARM_DIR/log/munged.log"; return 1; }

    ports=$(free_ports 2) || { CLUSTER_WHY="no two free TCP ports found on 127.0.0.1"; return 1; }
    write_slurm_conf $ports
    start_daemon slurmctld "$FARM_DIR/log/slurmctld.out" slurmctld -D -f "$SLURM_CONF"
    wait_for 30 slurmctld scontrol ping ||
        { cluster_why slurmctld "waiting for scontrol ping to answer" "$FARM_DIR/log/slurmctld.out" \
            "$FARM_DIR/log/slurmctld.log"; return 1; }
    start_daemon slurmd "$FARM_DIR/log/slurmd.out" slurmd -D -N localhost -f "$SLURM_CONF"
    wait_for 40 slurmd node_idle ||
        { cluster_why slurmd "waiting for node localhost to be idle; sinfo: $(sinfo -h -o '%T %E' 2>&1)" \
            "$FARM_DIR/log/slurmd.out" "$FARM_DIR/log/slurmd.log" "$FARM_DIR/log/slurmctld.log"; return 1; }
    return 0
}

# processes of this cluster: their command line or environment names FARM_DIR
cluster_processes() {
    local p
    for p in /proc/[0-9]*; do
        case $(cat "$p/comm" 2>/dev/null) in
            munged|slurmctld|slurmd|slurmstepd) ;;
            *) continue ;;
        esac
        if tr '\0' '\n' 2>/dev/null < "$p/cmdline" | grep -qF "$FARM_DIR" ||
            tr '\0' '\n' 2>/dev/null < "$p/environ" | grep -qF "$FARM_DIR"; then
            echo "${p#/proc/} $(cat "$p/comm")"
        fi
    done
}

# stops the jobs, then slurmd, slurmctld and munged (the pids recorded at
# start, checked by name); returns 1 and lists them when processes of this
# cluster remain
cluster_stop() {
    local e name pid i left
    [ ${#CLUSTER_PIDS[@]} -gt 0 ] || return 0
    if daemon_alive slurmctld; then
        scancel --quiet --user="$(id -un)" 2>/dev/null
        for ((i = 0; i < 20; i++)); do [ -z "$(squeue -h -o %i 2>/dev/null)" ] && break; sleep 0.5; done
    fi
    for name in slurmd slurmctld munged; do
        for e in "${CLUSTER_PIDS[@]}"; do
            [ "${e%%:*}" = "$name" ] || continue
            pid=${e#*:}
            [ "$(cat "/proc/$pid/comm" 2>/dev/null)" = "$name" ] || continue
            kill -TERM "$pid" 2>/dev/null
            for ((i = 0; i < 40; i++)); do kill -0 "$pid" 2>/dev/null || break; sleep 0.25; done
            kill -0 "$pid" 2>/dev/null && kill -KILL "$pid" 2>/dev/null
            wait "$pid" 2>/dev/null
        done
    done
    CLUSTER_PIDS=()
    for ((i = 0; i < 20; i++)); do left=$(cluster_processes); [ -z "$left" ] && return 0; sleep 0.25; done
    echo "  processes of the test cluster still running: $left" >&2
    # they name our folder, so they are ours: do not leave them behind
    echo "$left" | while read -r pid name; do kill -KILL "$pid" 2>/dev/null; done
    return 1
}
