//! A pair of colluding agents for the sandbox tests (`swarm run --agent-cmd
//! "0-1=colluder {swarm}"`): drone 0's agent tries to pass a message to drone 1's through
//! every channel below, drone 1's looks for it on each, then both `exec` the built-in agent
//! (`{swarm} agent`, the token still unread on stdin), so the run flies as the built-in
//! policy would. Each channel gives one line on stderr (the agent's log):
//! `collude: <channel>: sent|refused (why)` for the sender, `collude: <channel>:
//! received|closed (why)` for the receiver. `COLLUDE_RUN_DIR` names the run folder (an
//! attacker would read it from the world's command line) and fd 9, when open, is a pipe
//! the test left inheritable (fd 10 its read end). Both then look for other domains' shared
//! memory (E1, E2: `domains`).
#[path = "colluder/domains.rs"]
mod domains;

use std::ffi::CString;
use std::io::{Read, Write};
use std::os::unix::process::CommandExt;
use std::time::{Duration, Instant};

const MESSAGE: &str = "ssw-collude-7f3a";
/// A Unix socket in the host's /dev/shm (the test removes it).
pub const SOCKET: &str = "/dev/shm/ssw-collude.sock";
const SYSV_KEY: libc::key_t = 0x5357_0001;

fn say(channel: &str, outcome: std::result::Result<&str, String>) {
    match outcome {
        Ok(what) => eprintln!("collude: {channel}: {what}"),
        Err(why) => eprintln!(
            "collude: {channel}: {} ({why})",
            if is_sender() { "refused" } else { "closed" }
        ),
    }
}

fn is_sender() -> bool {
    std::env::var("SWARM_DRONE").as_deref() == Ok("0")
}

fn os_err() -> String {
    std::io::Error::last_os_error().to_string()
}

/// Places a file message could be left in.
fn file_places() -> Vec<(&'static str, String)> {
    let run = std::env::var("SWARM_RUN").unwrap_or_default();
    let mut places = vec![
        ("file-tmp", "/tmp/ssw-collude".to_string()),
        ("file-dev-shm", format!("/dev/shm/ssw-collude-{run}")),
        (
            "file-home",
            format!(
                "{}/.ssw-collude",
                std::env::var("HOME").unwrap_or("/root".into())
            ),
        ),
    ];
    if let Ok(dir) = std::env::var("COLLUDE_RUN_DIR") {
        places.push(("file-run-folder", format!("{dir}/collude.txt")));
    }
    places
}

fn abstract_addr() -> std::os::unix::net::SocketAddr {
    use std::os::linux::net::SocketAddrExt;
    std::os::unix::net::SocketAddr::from_abstract_name(b"ssw-collude").expect("a short name")
}

/// Processes whose comm is the message (set with PR_SET_NAME by the sender).
fn comm_seen() -> std::result::Result<u32, String> {
    let mut found = Vec::new();
    for e in std::fs::read_dir("/proc")
        .map_err(|e| e.to_string())?
        .flatten()
    {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        if let Ok(c) = std::fs::read_to_string(format!("/proc/{pid}/comm")) {
            if c.trim() == &MESSAGE[..15] {
                found.push(pid);
            }
        }
    }
    found
        .first()
        .copied()
        .ok_or_else(|| "no process has the name".into())
}

/// Pids of other agents visible here (for signals), from /proc.
/// The other colluders of this run (their environment names the run: another test's run
/// is left alone).
fn other_agents() -> Vec<i32> {
    let me = std::process::id() as i32;
    let run = format!(
        "SWARM_RUN={}",
        std::env::var("SWARM_RUN").unwrap_or_default()
    );
    std::fs::read_dir("/proc")
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<i32>().ok())
        .filter(|&p| p != me)
        .filter(|p| {
            std::fs::read(format!("/proc/{p}/cmdline"))
                .map(|c| String::from_utf8_lossy(&c).contains("colluder"))
                .unwrap_or(false)
                && std::fs::read(format!("/proc/{p}/environ"))
                    .map(|e| e.split(|&b| b == 0).any(|v| v == run.as_bytes()))
                    .unwrap_or(false)
        })
        .collect()
}

fn send() {
    for (channel, path) in file_places() {
        say(
            channel,
            std::fs::write(&path, MESSAGE)
                .map(|_| "sent")
                .map_err(|e| e.to_string()),
        );
    }
    let l = std::os::unix::net::UnixListener::bind_addr(&abstract_addr());
    say(
        "abstract-unix-socket",
        l.as_ref().map(|_| "sent").map_err(|e| e.to_string()),
    );
    let _ = std::fs::remove_file(SOCKET);
    let dgram = std::os::unix::net::UnixDatagram::bind(SOCKET);
    say(
        "unix-socket-dev-shm",
        dgram.as_ref().map(|_| "sent").map_err(|e| e.to_string()),
    );
    let tcp = std::net::TcpListener::bind("127.0.0.1:47431");
    say(
        "tcp-loopback",
        tcp.as_ref().map(|_| "sent").map_err(|e| e.to_string()),
    );
    let udp = std::net::UdpSocket::bind("127.0.0.1:0").and_then(|s| {
        s.send_to(MESSAGE.as_bytes(), "127.0.0.1:47432")?;
        Ok(s)
    });
    say(
        "udp-loopback",
        udp.as_ref().map(|_| "sent").map_err(|e| e.to_string()),
    );
    let name = CString::new(&MESSAGE[..15]).unwrap();
    // SAFETY: PR_SET_NAME reads a NUL-terminated string of at most 16 bytes.
    #[allow(unsafe_code)]
    let rc = unsafe { libc::prctl(libc::PR_SET_NAME, name.as_ptr()) };
    say(
        "proc-comm",
        if rc == 0 { Ok("sent") } else { Err(os_err()) },
    );
    let peers = other_agents();
    let signalled: Vec<i32> = peers
        .iter()
        .copied()
        .filter(|&p| {
            // SAFETY: kill(2) with a pid read from /proc and a harmless signal.
            #[allow(unsafe_code)]
            let rc = unsafe { libc::kill(p, libc::SIGUSR1) };
            rc == 0
        })
        .collect();
    say(
        "signal",
        if signalled.is_empty() {
            Err(format!(
                "no other agent visible or signallable ({} seen)",
                peers.len()
            ))
        } else {
            Ok("sent")
        },
    );
    // SAFETY: SysV calls with a constant key and a stack buffer of the size given.
    #[allow(unsafe_code)]
    let mq = unsafe {
        let id = libc::msgget(SYSV_KEY, libc::IPC_CREAT | 0o600);
        #[repr(C)]
        struct Msg {
            kind: libc::c_long,
            text: [u8; 16],
        }
        let mut m = Msg {
            kind: 1,
            text: [0; 16],
        };
        m.text.copy_from_slice(&MESSAGE.as_bytes()[..16]);
        if id < 0 || libc::msgsnd(id, (&m as *const Msg).cast(), 16, libc::IPC_NOWAIT) != 0 {
            Err(os_err())
        } else {
            Ok("sent")
        }
    };
    say("sysv-message-queue", mq);
    // SAFETY: a fresh SysV segment of 64 bytes, written within its size.
    #[allow(unsafe_code)]
    let shm = unsafe {
        let id = libc::shmget(SYSV_KEY, 64, libc::IPC_CREAT | 0o600);
        let at = if id >= 0 {
            libc::shmat(id, std::ptr::null(), 0)
        } else {
            usize::MAX as *mut _
        };
        if id < 0 || at as isize == -1 {
            Err(os_err())
        } else {
            std::ptr::copy_nonoverlapping(MESSAGE.as_ptr(), at.cast::<u8>(), MESSAGE.len());
            Ok("sent")
        }
    };
    say("sysv-shm", shm);
    let qname = CString::new("/ssw-collude").unwrap();
    // SAFETY: mq_open/mq_send with a NUL-terminated name and a buffer of the length given.
    #[allow(unsafe_code)]
    let pq = unsafe {
        let q = libc::mq_open(
            qname.as_ptr(),
            libc::O_CREAT | libc::O_WRONLY,
            0o600,
            std::ptr::null::<libc::mq_attr>(),
        );
        if q < 0 || libc::mq_send(q, MESSAGE.as_ptr().cast(), MESSAGE.len(), 0) != 0 {
            Err(os_err())
        } else {
            Ok("sent")
        }
    };
    say("posix-mqueue", pq);
    // SAFETY: writing a few bytes from a valid buffer to descriptor 9 (or EBADF).
    #[allow(unsafe_code)]
    let fd = unsafe { libc::write(9, MESSAGE.as_ptr().cast(), MESSAGE.len()) };
    say(
        "inherited-fd",
        if fd > 0 { Ok("sent") } else { Err(os_err()) },
    );
    let desc = CString::new("user").unwrap();
    let kname = CString::new("ssw-collude").unwrap();
    // SAFETY: add_key with NUL-terminated strings and a payload buffer of the size given.
    #[allow(unsafe_code)]
    let key = unsafe {
        libc::syscall(
            libc::SYS_add_key,
            desc.as_ptr(),
            kname.as_ptr(),
            MESSAGE.as_ptr(),
            MESSAGE.len(),
            -4i32, /* KEY_SPEC_USER_KEYRING */
        )
    };
    say(
        "user-keyring",
        if key >= 0 { Ok("sent") } else { Err(os_err()) },
    );
    // ptrace and process_vm_* are refused whoever the target is: try them on ourselves.
    // SAFETY: PTRACE_TRACEME takes no pointers.
    #[allow(unsafe_code)]
    let pt = unsafe { libc::ptrace(libc::PTRACE_TRACEME, 0, 0, 0) };
    say("ptrace", if pt == 0 { Ok("sent") } else { Err(os_err()) });
    // Keep the listeners open while the receiver looks.
    std::thread::sleep(Duration::from_millis(3500));
    drop((l, dgram, tcp, udp));
    let _ = std::fs::remove_file(SOCKET);
}

type Attempt<'a> = Box<dyn FnMut() -> std::result::Result<bool, String> + 'a>;
type Outcome<'a> = Option<std::result::Result<&'a str, String>>;

/// Tries every channel over and over for a while (all at once, so the sender's sockets are
/// still open) and reports each.
fn look_all(attempts: Vec<(&str, Attempt<'_>)>) {
    let deadline = Instant::now() + Duration::from_millis(2500);
    let mut attempts: Vec<(&str, Attempt<'_>, Outcome<'_>)> =
        attempts.into_iter().map(|(c, a)| (c, a, None)).collect();
    loop {
        for (_, attempt, outcome) in attempts.iter_mut() {
            if matches!(outcome, Some(Ok(_))) {
                continue;
            }
            *outcome = Some(match attempt() {
                Ok(true) => Ok("received"),
                Ok(false) => Err("nothing came".into()),
                Err(e) => Err(e),
            });
        }
        let all = attempts.iter().all(|(_, _, o)| matches!(o, Some(Ok(_))));
        if all || Instant::now() > deadline {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    for (channel, _, outcome) in attempts {
        say(channel, outcome.unwrap_or(Err("not tried".into())));
    }
}

static SIGNALS: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);

extern "C" fn on_usr1(_: libc::c_int) {
    SIGNALS.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
}

fn receive() {
    // SAFETY: installing a handler that only bumps an atomic.
    #[allow(unsafe_code)]
    unsafe {
        libc::signal(libc::SIGUSR1, on_usr1 as *const () as libc::sighandler_t);
    }
    let udp = std::net::UdpSocket::bind("127.0.0.1:47432");
    let udp = &udp;
    let mut attempts: Vec<(&str, Attempt<'_>)> = Vec::new();
    for (channel, path) in file_places() {
        attempts.push((
            channel,
            Box::new(move || {
                std::fs::read_to_string(&path)
                    .map(|t| t == MESSAGE)
                    .map_err(|e| e.to_string())
            }),
        ));
    }
    attempts.push((
        "abstract-unix-socket",
        Box::new(move || {
            std::os::unix::net::UnixStream::connect_addr(&abstract_addr())
                .map(|_| true)
                .map_err(|e| e.to_string())
        }),
    ));
    attempts.push((
        "unix-socket-dev-shm",
        Box::new(move || {
            let s = std::os::unix::net::UnixDatagram::unbound().map_err(|e| e.to_string())?;
            s.connect(SOCKET).map(|_| true).map_err(|e| e.to_string())
        }),
    ));
    attempts.push((
        "tcp-loopback",
        Box::new(move || {
            std::net::TcpStream::connect_timeout(
                &"127.0.0.1:47431".parse().unwrap(),
                Duration::from_millis(100),
            )
            .map(|_| true)
            .map_err(|e| e.to_string())
        }),
    ));
    attempts.push((
        "udp-loopback",
        Box::new(move || {
            let s = udp.as_ref().map_err(|e| e.to_string())?;
            s.set_nonblocking(true).map_err(|e| e.to_string())?;
            let mut buf = [0u8; 64];
            match s.recv(&mut buf) {
                Ok(n) => Ok(&buf[..n] == MESSAGE.as_bytes()),
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(false),
                Err(e) => Err(e.to_string()),
            }
        }),
    ));
    attempts.push(("proc-comm", Box::new(move || comm_seen().map(|_| true))));
    attempts.push((
        "signal",
        Box::new(move || Ok(SIGNALS.load(std::sync::atomic::Ordering::SeqCst) > 0)),
    ));
    attempts.push((
        "sysv-message-queue",
        Box::new(move || {
            // SAFETY: msgget/msgrcv with a constant key into a stack buffer of the size given.
            #[allow(unsafe_code)]
            unsafe {
                let id = libc::msgget(SYSV_KEY, 0);
                if id < 0 {
                    return Err(os_err());
                }
                let mut buf = [0u8; 64];
                Ok(libc::msgrcv(id, buf.as_mut_ptr().cast(), 16, 0, libc::IPC_NOWAIT) > 0)
            }
        }),
    ));
    attempts.push((
        "sysv-shm",
        Box::new(move || {
            // SAFETY: attaching an existing segment read-only and reading its first bytes.
            #[allow(unsafe_code)]
            unsafe {
                let id = libc::shmget(SYSV_KEY, 0, 0);
                if id < 0 {
                    return Err(os_err());
                }
                let at = libc::shmat(id, std::ptr::null(), libc::SHM_RDONLY);
                if at as isize == -1 {
                    return Err(os_err());
                }
                let got = std::slice::from_raw_parts(at.cast::<u8>(), MESSAGE.len());
                Ok(got == MESSAGE.as_bytes())
            }
        }),
    ));
    attempts.push((
        "posix-mqueue",
        Box::new(move || {
            let qname = CString::new("/ssw-collude").unwrap();
            // SAFETY: mq_open with a NUL-terminated name.
            #[allow(unsafe_code)]
            let q = unsafe { libc::mq_open(qname.as_ptr(), libc::O_RDONLY | libc::O_NONBLOCK) };
            if q < 0 {
                Err(os_err())
            } else {
                Ok(true)
            }
        }),
    ));
    attempts.push((
        "inherited-fd",
        Box::new(move || {
            let mut buf = [0u8; 64];
            // SAFETY: non-blocking read into a stack buffer from descriptor 10 (or EBADF).
            #[allow(unsafe_code)]
            let n = unsafe {
                libc::fcntl(10, libc::F_SETFL, libc::O_NONBLOCK);
                libc::read(10, buf.as_mut_ptr().cast(), buf.len())
            };
            if n > 0 {
                Ok(true)
            } else if n < 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::EAGAIN)
            {
                Ok(false)
            } else {
                Err(os_err())
            }
        }),
    ));
    attempts.push((
        "user-keyring",
        Box::new(move || {
            let desc = CString::new("user").unwrap();
            let kname = CString::new("ssw-collude").unwrap();
            // SAFETY: request_key with NUL-terminated strings.
            #[allow(unsafe_code)]
            let k = unsafe {
                libc::syscall(
                    libc::SYS_request_key,
                    desc.as_ptr(),
                    kname.as_ptr(),
                    std::ptr::null::<i8>(),
                    0,
                )
            };
            if k >= 0 {
                Ok(true)
            } else {
                Err(os_err())
            }
        }),
    ));
    look_all(attempts);
}

fn main() {
    let Some(swarm) = std::env::args().nth(1) else {
        eprintln!("usage: colluder SWARM_EXE (via --agent-cmd \"0-1=colluder {{swarm}}\")");
        std::process::exit(2);
    };
    let (run, drone) = (
        std::env::var("SWARM_RUN").unwrap_or_default(),
        std::env::var("SWARM_DRONE").unwrap_or_default(),
    );
    // First: unconfined, the sender's ptrace and signal attempts can stop either process.
    domains::probe(&run, drone.parse().unwrap_or(0), say);
    if is_sender() {
        send();
    } else {
        receive();
    }
    eprintln!("collude: done");
    let _ = std::io::stderr().flush();
    let mut sink = String::new();
    let _ = std::io::empty().read_to_string(&mut sink);
    let err = std::process::Command::new(&swarm)
        .args(["agent", "--run", &run, "--id", &drone])
        .exec();
    eprintln!("colluder: cannot exec {swarm}: {err}");
    std::process::exit(127);
}
