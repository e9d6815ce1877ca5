"""The entry's process, sandboxed as far as this machine allows, and gone as a whole when its episode or worker ends.

The supervisor starts this file as a small launcher (`python -I -S sandbox.py CONFIG`, standard library only) that
sets up the entry's process and then waits for it:

- **own session and process group** (`setsid`), and the launcher is a child subreaper: whatever the entry starts
  and abandons (a daemon, a `setsid` child) is re-parented to the launcher, which kills it when the entry ends;
- as root, **new PID, mount, network and IPC namespaces**: the entry runs under a small init (PID 1) of the
  launcher's; when the entry ends, init exits and the kernel kills everything left inside. Without root the
  launcher tries the same inside a user namespace of its own;
- inside the mount namespace: a fresh `/proc` (only the entry's own processes are visible), the kit, the results
  folder and the caches bound **read-only**, and the folders the entry needs (its interpreter, the kit, its own
  folder) made reachable for its uid when a parent folder is private to root (e.g. a Python under /root);
- as root, an **unprivileged uid and gid** (one per running entry, from `ENTRY_UID_BASE`; a lock file per uid),
  no supplementary groups, `no_new_privs`: the entry cannot write the kit's files, signal or ptrace the env side,
  or read its memory;
- **no network** (a network namespace with only a loopback device);
- rlimits: private writable memory (`RLIMIT_DATA`), processes of its uid (`RLIMIT_NPROC`, as root), no core files.

What could be applied is written as one JSON line to the status descriptor before the entry's interpreter starts;
`describe` turns it into the line the evaluator prints. When the entry ends, the launcher exits with the entry's
own status (killed by the same signal, or the same exit code), so the supervisor can say how it died.
"""
from __future__ import annotations

import ctypes
import errno
import fcntl
import json
import os
import signal
import socket
import stat
import struct
import sys
import time

CLONE_NEWNS, CLONE_NEWUTS, CLONE_NEWIPC = 0x00020000, 0x04000000, 0x08000000
CLONE_NEWUSER, CLONE_NEWPID, CLONE_NEWNET = 0x10000000, 0x20000000, 0x40000000
MS_RDONLY, MS_NOSUID, MS_NODEV, MS_NOEXEC = 1, 2, 4, 8
MS_REMOUNT, MS_BIND, MS_REC, MS_PRIVATE = 32, 4096, 16384, 1 << 18
PR_SET_PDEATHSIG, PR_SET_CHILD_SUBREAPER, PR_SET_NO_NEW_PRIVS = 1, 36, 38
SIOCGIFFLAGS, SIOCSIFFLAGS, IFF_UP = 0x8913, 0x8914, 0x1

ENTRY_UID_BASE = int(os.environ.get("MS2021_ENTRY_UID_BASE", "59000"))
ENTRY_UID_COUNT = 512
NPROC_LIMIT = 512  # processes and threads of the entry's uid; a fork bomb stops here
_libc = ctypes.CDLL(None, use_errno=True)


def _check(result: int, what: str) -> None:
    if result != 0:
        err = ctypes.get_errno()
        raise OSError(err, f"{what}: {os.strerror(err)}")


def prctl(option: int, value: int) -> None:
    _check(_libc.prctl(option, ctypes.c_ulong(value), 0, 0, 0), f"prctl({option})")


def unshare(flags: int) -> None:
    _check(_libc.unshare(flags), "unshare")


def mount(source, target, fstype, flags: int, data=None) -> None:
    encode = (lambda s: None if s is None else os.fsencode(s))
    _check(_libc.mount(encode(source), encode(target), encode(fstype), ctypes.c_ulong(flags), encode(data)),
           f"mount {target}")


# ---- the supervisor's side ----

def reserve_uid(base: int = ENTRY_UID_BASE, count: int = ENTRY_UID_COUNT):
    """(uid, lock file) of a uid no account has and no process runs as, held while the file stays open; None when
    none is free. Several evaluators on one machine (e.g. Ray actors) each get their own."""
    import pwd

    running = uids_with_processes()
    for uid in range(base, base + count):
        if uid in running:
            continue
        try:
            pwd.getpwuid(uid)
            continue
        except KeyError:
            pass
        lock = os.fdopen(os.open(os.path.join(lock_dir(), f"{uid}.lock"), os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o600))
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        if uid in uids_with_processes():  # taken between the scan and the lock by an evaluator without locks
            lock.close()
            continue
        return uid, lock
    return None


def lock_dir() -> str:
    """A folder of this user's alone for the uid locks (never a world-writable one, where an entry could plant links)."""
    import tempfile

    path = os.path.join(tempfile.gettempdir(), f"ms2021-entry-uids-{os.geteuid()}")
    os.makedirs(path, mode=0o700, exist_ok=True)
    info = os.lstat(path)
    if not stat.S_ISDIR(info.st_mode) or info.st_uid != os.geteuid() or info.st_mode & 0o077:
        raise PermissionError(f"{path} is not a private folder of uid {os.geteuid()}")
    return path


def uids_with_processes() -> set:
    return {_owner(name) for name in os.listdir("/proc") if name.isdigit()} - {None}


def kill_uid(uid: int, rounds: int = 50) -> int:
    """SIGKILL every process of `uid` until none is left (root only); returns how many were killed."""
    killed = 0
    for _ in range(rounds):
        pids = [int(n) for n in os.listdir("/proc") if n.isdigit() and _owner(n) == uid]
        if not pids:
            break
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
                killed += 1
            except OSError:
                pass
        time.sleep(0.01)
    return killed


def _owner(pid: str):
    """The real uid of process `pid` (from its status: /proc/PID itself belongs to root once a process makes itself
    non-dumpable)."""
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("Uid:"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return None


def describe(measures: dict) -> str:
    """One line: what protects the entry's process here, and what could not be had."""
    have = [name for name, value in measures.items() if value is True]
    missing = [f"{name} ({value})" for name, value in measures.items() if isinstance(value, str)]
    line = "entry sandbox: " + (", ".join(have) if have else "nothing")
    return line + ("; not available: " + "; ".join(missing) if missing else "")


def mirror_tree(source: str, target: str, uid, link_whole=None) -> None:
    """`target` as a writable copy of `source` that costs no copying: the same folders, owned by `uid`, whose files
    are links to the originals (dot files such as lock files are left out). What an entry adds or replaces stays in
    its copy; the originals cannot be written through the links by its uid. A folder for which
    `link_whole(path relative to source)` holds is one link (thousands of links cost seconds to remove)."""
    for folder, subfolders, files in os.walk(source):
        rel = os.path.relpath(folder, source)
        made = os.path.normpath(os.path.join(target, rel))
        os.makedirs(made, exist_ok=True)
        if uid is not None:
            os.chown(made, uid, uid)
        whole = [name for name in subfolders
                 if link_whole is not None and link_whole(os.path.normpath(os.path.join(rel, name)))]
        subfolders[:] = [name for name in subfolders if name not in whole]
        for name in files + whole:
            if not name.startswith("."):
                os.symlink(os.path.join(folder, name), os.path.join(made, name))


STATUS_WAIT_S = 30.0  # the launcher answers in well under a second; it may wait on a loaded machine
_described: set = set()


class EntryProcess:
    """One sandboxed entry process as the supervisor holds it: its launcher, its uid, its private home.

    `argv` and `env` start the entry's interpreter; `keep_fds` are the descriptors it inherits (its socket, its
    trace file); `output_fd`, where given, becomes its stdout and stderr. `needed_paths` must stay reachable for
    its uid; `read_only_paths` are bound read-only for it."""

    def __init__(self, argv: list, env: dict, keep_fds: tuple, memory_gb: float, needed_paths: list,
                 read_only_paths: list, own_copies: dict = None, namespaces: bool = True, output_fd: int = None):
        import subprocess
        import tempfile

        self.uid, self._uid_lock = None, None
        if os.geteuid() == 0:
            reserved = reserve_uid()
            if reserved is not None:
                self.uid, self._uid_lock = reserved
        self.home = tempfile.mkdtemp(prefix="ms2021-entry-")
        runtime = os.path.join(self.home, "xdg-runtime")
        os.mkdir(runtime, 0o700)
        if self.uid is not None:
            for folder in (self.home, runtime):
                os.chown(folder, self.uid, self.uid)
        env = dict(env, HOME=self.home, XDG_RUNTIME_DIR=runtime, XDG_CACHE_HOME=os.path.join(self.home, ".cache"),
                   USER="entrant", LOGNAME="entrant", PYTHONDONTWRITEBYTECODE="1")
        # {environment variable: (folder, link_whole)}: the entry gets its own writable copy of each (the kit's
        # caches: an env the entry builds may generate objects the evaluation has not needed yet)
        for variable, (source, link_whole) in (own_copies or {}).items():
            if os.path.isdir(source):
                copy = os.path.join(self.home, "copies", variable)
                mirror_tree(source, copy, self.uid, link_whole)
                env[variable] = copy
        status_read, status_write = os.pipe()
        config = {"parent_pid": os.getpid(), "uid": self.uid, "gid": self.uid, "namespaces": namespaces,
                  "argv": list(argv), "env": env, "cwd": self.home, "keep_fds": list(keep_fds),
                  "status_fd": status_write, "memory_bytes": int(memory_gb * 2**30) if memory_gb else 0,
                  "needed_paths": sorted({os.path.realpath(p) for p in list(needed_paths) + [self.home]
                                          if os.path.exists(p)}),
                  "read_only_paths": sorted({os.path.realpath(p) for p in read_only_paths if os.path.exists(p)})}
        try:
            self.proc = subprocess.Popen([sys.executable, "-I", "-S", os.path.abspath(__file__), json.dumps(config)],
                                         pass_fds=(*keep_fds, status_write), stdin=subprocess.DEVNULL,
                                         stdout=output_fd, stderr=output_fd)
        finally:
            os.close(status_write)
        self.measures = _read_status(status_read)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def describe_once(self) -> None:
        """Print what protects the entry, once per evaluator process and set of measures."""
        line = describe(self.measures)
        kind = "".join(c for c in line if not c.isdigit())  # the same measures with another uid: said already
        if kind not in _described:
            _described.add(kind)
            print(line, file=sys.stderr, flush=True)

    def dump_stack(self) -> None:
        """Ask the entry's faulthandler where it is (passed on by the launcher)."""
        _kill_quietly(self.proc.pid, signal.SIGUSR1)

    def poll(self):
        return self.proc.poll()

    def stop(self, grace_s: float = 3.0) -> int:
        """End the entry and all it started; return the launcher's exit status (the entry's own, if it had ended)."""
        import shutil
        import subprocess

        if self.proc.poll() is None:
            try:
                self.proc.wait(timeout=0.5)  # an entry that just died: its launcher is reaping and cleaning up
            except subprocess.TimeoutExpired:
                self.proc.send_signal(signal.SIGTERM)
                try:
                    self.proc.wait(timeout=grace_s)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait()
        if self.uid is not None:
            kill_uid(self.uid)
        shutil.rmtree(self.home, ignore_errors=True)
        if self._uid_lock is not None:
            self._uid_lock.close()
            self._uid_lock = None
        return self.proc.returncode


def _read_status(fd: int) -> dict:
    import select

    data = b""
    deadline = time.monotonic() + STATUS_WAIT_S
    try:
        while b"\n" not in data and time.monotonic() < deadline:
            ready, _, _ = select.select([fd], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                break
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            data += chunk
    finally:
        os.close(fd)
    try:
        measures = json.loads(data.split(b"\n", 1)[0].decode())
        return measures if isinstance(measures, dict) else {"launch": "no report"}
    except (UnicodeDecodeError, json.JSONDecodeError):
        return {"launch": "the launcher did not report (it failed to start the entry)"}


# ---- the launcher (this file run as a script) ----

def searchable_by_others(path: str) -> bool:
    return bool(os.stat(path).st_mode & stat.S_IXOTH)


def blocked_ancestors(paths: list[str]) -> dict[str, set[str]]:
    """{folder that others cannot enter: names of its children on the way to `paths`}, outermost first."""
    blocked: dict[str, set[str]] = {}
    for path in paths:
        parts = os.path.realpath(path).split(os.sep)[1:]
        current = "/"
        for name in parts:
            if name and not searchable_by_others(current):
                blocked.setdefault(current, set()).add(name)
            current = os.path.join(current, name)
    return dict(sorted(blocked.items(), key=lambda item: item[0].count(os.sep)))


def open_up(folder: str, keep: set[str]) -> None:
    """Cover `folder` with an empty world-enterable tmpfs that holds only `keep`, bound from the original (this mount
    namespace only): the entry's uid reaches what it needs there and sees nothing else."""
    handles = {}
    for name in keep:
        try:
            handles[name] = os.open(os.path.join(folder, name), os.O_PATH)
        except FileNotFoundError:
            pass
    mode = stat.S_IMODE(os.stat(folder).st_mode) | 0o111
    mount("tmpfs", folder, "tmpfs", MS_NOSUID | MS_NODEV, f"mode={mode:o},size=64k")
    for name, handle in handles.items():
        target = os.path.join(folder, name)
        if stat.S_ISDIR(os.fstat(handle).st_mode):
            os.mkdir(target)
        else:
            open(target, "w").close()
        mount(f"/proc/self/fd/{handle}", target, None, MS_BIND | MS_REC)
        os.close(handle)


def read_only(path: str) -> None:
    mount(path, path, None, MS_BIND | MS_REC)
    mount(None, path, None, MS_BIND | MS_REMOUNT | MS_RDONLY)


def loopback_up() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        request = struct.pack("16sH", b"lo", 0)
        flags = struct.unpack("16sH", fcntl.ioctl(s, SIOCGIFFLAGS, request)[:18])[1]
        fcntl.ioctl(s, SIOCSIFFLAGS, struct.pack("16sH", b"lo", flags | IFF_UP))


def _write_id_maps(uid: int, gid: int) -> None:
    with open("/proc/self/setgroups", "w") as f:
        f.write("deny")
    with open("/proc/self/uid_map", "w") as f:
        f.write(f"{uid} {uid} 1")
    with open("/proc/self/gid_map", "w") as f:
        f.write(f"{gid} {gid} 1")


def set_up_mounts(config: dict, measures: dict) -> None:
    """In the new mount namespace (and PID namespace): private propagation, a /proc of our own, read-only kit."""
    mount(None, "/", None, MS_REC | MS_PRIVATE)
    try:
        mount("proc", "/proc", "proc", MS_NOSUID | MS_NODEV | MS_NOEXEC)
        measures["own /proc"] = True
    except OSError as err:
        measures["own /proc"] = str(err)
    if config.get("uid") is not None:
        try:
            for folder, keep in blocked_ancestors(config["needed_paths"]).items():
                open_up(folder, keep)
        except OSError as err:
            measures["entry uid"] = f"its interpreter or folders are not reachable: {err}"
    try:
        for path in config["read_only_paths"]:
            if os.path.exists(path):
                read_only(path)
        measures["kit and results read-only"] = True
    except OSError as err:
        measures["kit and results read-only"] = str(err)


def drop_privileges(uid: int, gid: int) -> None:
    os.setgroups([])
    os.setresgid(gid, gid, gid)
    os.setresuid(uid, uid, uid)
    if os.getuid() != uid or os.geteuid() != uid:
        raise OSError(errno.EPERM, "uid did not change")


def apply_rlimits(config: dict, as_other_uid: bool) -> None:
    import resource

    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    if config.get("memory_bytes"):
        _, hard = resource.getrlimit(resource.RLIMIT_DATA)
        limit = config["memory_bytes"] if hard == resource.RLIM_INFINITY else min(config["memory_bytes"], hard)
        resource.setrlimit(resource.RLIMIT_DATA, (limit, hard))
    if as_other_uid:
        resource.setrlimit(resource.RLIMIT_NPROC, (NPROC_LIMIT, NPROC_LIMIT))


def exec_entry(config: dict, measures: dict, status_fd: int) -> None:
    """In the entry's own process: drop to its uid, set its limits, say what holds, and become its interpreter."""
    try:
        uid = config.get("uid")
        dropped = False
        if uid is not None and isinstance(measures.get("entry uid"), bool):
            try:
                drop_privileges(uid, config["gid"])
                dropped = True
            except OSError as err:
                measures["entry uid"] = str(err)
        if dropped:
            measures[f"entry uid {uid}"] = measures.pop("entry uid")
            prctl(PR_SET_PDEATHSIG, signal.SIGKILL)  # a change of uid clears it
        elif os.geteuid() == 0 and not config.get("user_namespace"):
            # an entry never runs as root: better no entry than one that could undo every other measure
            reason = measures.get("entry uid") if isinstance(measures.get("entry uid"), str) else "no free uid"
            measures["refused"] = f"the entry would run as root ({reason})"
            os.write(status_fd, (json.dumps(measures) + "\n").encode())
            os._exit(126)
        try:
            prctl(PR_SET_NO_NEW_PRIVS, 1)
            measures["no_new_privs"] = True
        except OSError as err:
            measures["no_new_privs"] = str(err)
        apply_rlimits(config, dropped)
        if dropped:
            measures[f"at most {NPROC_LIMIT} processes"] = True
        os.chdir(config["cwd"])
        os.write(status_fd, (json.dumps(measures) + "\n").encode())
        for fd in config["keep_fds"]:
            os.set_inheritable(fd, True)
        for sig in (signal.SIGUSR1, signal.SIGTERM):
            signal.signal(sig, signal.SIG_DFL)
        os.execve(config["argv"][0], config["argv"], config["env"])
    except BaseException as err:  # noqa: BLE001 (the entry never starts: say why on its error stream, exit 127)
        os.write(2, f"entry sandbox: the entry could not start: {type(err).__name__}: {err}\n".encode())
    os._exit(127)


def exit_like(status: int) -> None:
    """Exit the way the wait status `status` says a process ended."""
    if os.WIFSIGNALED(status):
        import resource

        sig = os.WTERMSIG(status)
        signal.signal(sig, signal.SIG_DFL)
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
        os.kill(os.getpid(), sig)
        time.sleep(1)
    os._exit(os.WEXITSTATUS(status) if os.WIFEXITED(status) else 1)


def wait_for(target: int, forward_to: list) -> int:
    """Reap children (orphans included) until `target` ends; return its wait status. SIGUSR1 is passed on (the
    stack dump), SIGTERM ends the target."""
    signal.signal(signal.SIGUSR1, lambda *_: _kill_quietly(forward_to[0], signal.SIGUSR1))
    signal.signal(signal.SIGTERM, lambda *_: _kill_quietly(forward_to[0], signal.SIGKILL))
    while True:
        try:
            pid, status = os.waitpid(-1, 0)
        except ChildProcessError:
            return 0
        if pid == target:
            return status


def _kill_quietly(pid: int, sig: int) -> None:
    try:
        os.kill(pid, sig)
    except OSError:
        pass


def children_of(parent: int) -> list[int]:
    found = []
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            if int(fields[1]) == parent:
                found.append(int(name))
        except (OSError, IndexError, ValueError):
            pass
    return found


def kill_descendants(rounds: int = 50) -> None:
    """SIGKILL every process below this one, and reap them (as subreaper, abandoned ones are our children)."""
    for _ in range(rounds):
        tree, frontier = [], children_of(os.getpid())
        while frontier:
            tree.extend(frontier)
            frontier = [c for p in frontier for c in children_of(p)]
        if not tree:
            return
        for pid in tree:
            _kill_quietly(pid, signal.SIGKILL)
        deadline = time.monotonic() + 0.2
        while time.monotonic() < deadline:
            try:
                if os.waitpid(-1, os.WNOHANG)[0] == 0:
                    time.sleep(0.005)
            except ChildProcessError:
                break


def launcher_main(config: dict) -> None:
    for sig in (signal.SIGUSR1, signal.SIGTERM):  # until the entry is there to pass them to
        signal.signal(sig, signal.SIG_IGN)
    status_fd = config["status_fd"]
    os.set_inheritable(status_fd, False)  # closed by the entry's exec, so the supervisor sees the line end
    measures: dict = {}
    os.setsid()
    measures["own process group"] = True
    prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != config["parent_pid"]:  # the supervisor died before the request took effect
        os._exit(1)
    prctl(PR_SET_CHILD_SUBREAPER, 1)
    measures["abandoned processes killed"] = True
    root = os.geteuid() == 0
    uid = config.get("uid")
    namespaces = False
    if config.get("namespaces", True):
        flags = CLONE_NEWPID | CLONE_NEWNS | CLONE_NEWNET | CLONE_NEWIPC | CLONE_NEWUTS
        try:
            if root:
                unshare(flags)
            else:
                real_uid, real_gid = os.getuid(), os.getgid()
                unshare(flags | CLONE_NEWUSER)
                _write_id_maps(real_uid, real_gid)
                config["user_namespace"] = True
            namespaces = True
        except OSError as err:
            measures["PID and network namespaces"] = f"{err.strerror or err} ({'as root' if root else 'not root'})"
    if root and uid is None:
        measures["entry uid"] = "no free uid in the sandbox's range"
    if uid is not None:
        measures["entry uid"] = True
        if not namespaces and blocked_ancestors(config["needed_paths"]):
            measures["entry uid"] = ("its interpreter or folders lie below a folder others cannot enter "
                                     f"({next(iter(blocked_ancestors(config['needed_paths'])))}) and there is no "
                                     "mount namespace to open it")
    elif not root:
        measures["own uid"] = "not root: the entry runs as this evaluator's uid"
    report_read, report_write = os.pipe()
    top = os.fork()
    if top == 0:
        os.close(report_read)
        prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
        if not namespaces:
            os.close(report_write)
            exec_entry(config, measures, status_fd)
        measures["PID namespace"] = True
        measures["no network"] = True
        try:
            set_up_mounts(config, measures)
            loopback_up()
        except OSError as err:
            measures["mount namespace"] = str(err)
        entry = os.fork()
        if entry == 0:
            os.close(report_write)
            exec_entry(config, measures, status_fd)
        os.close(status_fd)
        status = wait_for(entry, [entry])
        os.write(report_write, f"{status}\n".encode())
        os._exit(0)  # init leaves: the kernel kills whatever is left in the namespace
    os.close(status_fd)
    os.close(report_write)
    status = wait_for(top, [top])
    if namespaces:
        reported = os.read(report_read, 64).decode().strip()
        status = int(reported) if reported.lstrip("-").isdigit() else status
    kill_descendants()
    if root and uid is not None:
        kill_uid(uid)  # anything of the entry's uid that left the tree (no PID namespace to end it)
    exit_like(status)


if __name__ == "__main__":
    launcher_main(json.loads(sys.argv[1]))
