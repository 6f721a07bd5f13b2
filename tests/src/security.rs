//! DDS Security for the process tests: a keystore made by `scripts/keystore.sh`, enclaves broken
//! on purpose (expired, signed by another CA, tampered), the `ROS_SECURITY_*` settings of the test
//! process, and the independent Cyclone DDS peer (`tests/cyclone/secure_peer.c`, compiled against
//! Debian's libddsc with its security plugins).

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn run(cmd: &mut Command) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{cmd:?} failed: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A keystore in a fresh temporary folder (`keystore.sh create`, namespace /elbow).
pub struct Keystore {
    pub dir: PathBuf,
}

impl Keystore {
    pub fn create(label: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("limbact-ks-{}-{label}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        run(Command::new(repo().join("scripts/keystore.sh"))
            .arg("create")
            .arg(&dir)
            .args(["--namespace", "/elbow"]));
        Self { dir }
    }

    pub fn enclave_dir(&self, enclave: &str) -> PathBuf {
        self.dir
            .join("enclaves")
            .join(enclave.trim_start_matches('/'))
    }

    /// One more enclave (`keystore.sh enclave`), optionally with an end of validity.
    pub fn add_enclave(&self, enclave: &str, role: &str, not_after: Option<&str>) -> PathBuf {
        let mut c = Command::new(repo().join("scripts/keystore.sh"));
        c.arg("enclave").arg(&self.dir).args([enclave, role]);
        if let Some(n) = not_after {
            c.args(["--not-after", n]);
        }
        run(&mut c);
        self.enclave_dir(enclave)
    }

    /// A copy of `from` as `to` whose files are plain files (no links), to be broken on purpose.
    pub fn copy_enclave(&self, from: &str, to: &str) -> PathBuf {
        let dst = self.enclave_dir(to);
        std::fs::create_dir_all(&dst).expect("enclave dir");
        for f in limbact_ros::security::ENCLAVE_FILES {
            std::fs::copy(self.enclave_dir(from).join(f), dst.join(f)).expect("copy");
        }
        dst
    }

    /// Signs `xml` as S/MIME with this keystore's CA into `out` (as keystore.sh does).
    pub fn sign(&self, xml: &Path, out: &Path) {
        run(Command::new("openssl")
            .args(["smime", "-sign", "-text", "-in"])
            .arg(xml)
            .arg("-out")
            .arg(out)
            .arg("-signer")
            .arg(self.dir.join("public/permissions_ca.cert.pem"))
            .arg("-inkey")
            .arg(self.dir.join("private/permissions_ca.key.pem")));
    }

    /// Sets the test process's `ROS_SECURITY_*` for this keystore (children inherit them).
    pub fn export(&self, strategy: &str) {
        std::env::set_var("ROS_SECURITY_ENABLE", "true");
        std::env::set_var("ROS_SECURITY_STRATEGY", strategy);
        std::env::set_var("ROS_SECURITY_KEYSTORE", &self.dir);
        std::env::remove_var("ROS_SECURITY_ENCLAVE_OVERRIDE");
    }
}

impl Drop for Keystore {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// Runs a node executable to its end (at most `timeout`); returns (exit code, stderr). A node still
/// running after `timeout` is killed and reported as `None`.
pub fn run_to_end(exe: &str, ros_args: &[&str], timeout: Duration) -> (Option<i32>, String) {
    let log = std::env::temp_dir().join(format!("limbact-sec-{}-{exe}.log", std::process::id()));
    let file = std::fs::File::create(&log).expect("log");
    let mut child = Command::new(crate::graph::node_exe(exe))
        .arg("--ros-args")
        .args(ros_args)
        .stdout(std::process::Stdio::null())
        .stderr(file)
        .spawn()
        .expect("start");
    let start = Instant::now();
    let code = loop {
        if let Some(st) = child.try_wait().expect("wait") {
            break st.code();
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    let _ = std::fs::remove_file(&log);
    (code, text)
}

/// The Cyclone DDS peer, compiled once per test process from `tests/cyclone/` with `idlc` and
/// `cc` against Debian's `cyclonedds-dev` (the security plugins come with `libddsc0debian`).
pub struct CyclonePeer {
    exe: PathBuf,
}

/// Debian's Cyclone security plugins.
pub const CYCLONE_PLUGINS: &str = "/usr/lib/x86_64-linux-gnu/libddsc0debian";

/// What the peer printed: `mode=… discovered=N received=N published=N matched_readers=N topics=…`.
#[derive(Debug, Clone)]
pub struct PeerReport {
    pub line: String,
    pub discovered: u64,
    pub received: u64,
    pub published: u64,
    pub topics: String,
}

impl CyclonePeer {
    pub fn build() -> Self {
        for tool in ["idlc", "cc"] {
            assert!(
                Command::new("sh")
                    .args(["-c", &format!("command -v {tool}")])
                    .output()
                    .map(|o| o.status.success())
                    .unwrap_or(false),
                "{tool} not found: install Debian's cyclonedds-dev and cyclonedds-tools (.ci/run does)"
            );
        }
        assert!(
            Path::new(CYCLONE_PLUGINS)
                .join("libdds_security_auth.so")
                .exists(),
            "Cyclone's security plugins are not in {CYCLONE_PLUGINS} (Debian's libddsc0debian)"
        );
        let dir = std::env::temp_dir().join(format!("limbact-cyclone-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let src = repo().join("tests/cyclone");
        run(Command::new("idlc")
            .current_dir(&dir)
            .arg(src.join("peer.idl")));
        let exe = dir.join("secure_peer");
        run(Command::new("cc")
            .current_dir(&dir)
            .args(["-O1", "-I."])
            .arg("-o")
            .arg(&exe)
            .arg(src.join("secure_peer.c"))
            .arg(dir.join("peer.c"))
            .arg("-lddsc"));
        Self { exe }
    }

    /// Cyclone's configuration: loopback only, and with `enclave` the security plugins on its six
    /// files (None: an unsecured participant).
    pub fn config(enclave: Option<&Path>) -> String {
        let security = enclave.map(|d| {
            let f = |n: &str| format!("file:{}", d.join(n).display());
            format!(
                "<Security><Authentication><Library path=\"{p}/libdds_security_auth.so\" initFunction=\"init_authentication\" finalizeFunction=\"finalize_authentication\"/>\
                 <IdentityCA>{}</IdentityCA><IdentityCertificate>{}</IdentityCertificate><PrivateKey>{}</PrivateKey></Authentication>\
                 <AccessControl><Library path=\"{p}/libdds_security_ac.so\" initFunction=\"init_access_control\" finalizeFunction=\"finalize_access_control\"/>\
                 <PermissionsCA>{}</PermissionsCA><Governance>{}</Governance><Permissions>{}</Permissions></AccessControl>\
                 <Cryptographic><Library path=\"{p}/libdds_security_crypto.so\" initFunction=\"init_crypto\" finalizeFunction=\"finalize_crypto\"/></Cryptographic></Security>",
                f("identity_ca.cert.pem"), f("cert.pem"), f("key.pem"),
                f("permissions_ca.cert.pem"), f("governance.p7s"), f("permissions.p7s"),
                p = CYCLONE_PLUGINS
            )
        }).unwrap_or_default();
        format!(
            "<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface name=\"lo\"/></Interfaces>\
             <AllowMulticast>false</AllowMulticast></General><Discovery><ParticipantIndex>auto</ParticipantIndex>\
             <MaxAutoParticipantIndex>30</MaxAutoParticipantIndex><Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery>\
             {security}</Domain></CycloneDDS>"
        )
    }

    /// Runs `secure_peer MODE NS SECONDS` with `enclave`'s credentials (None: none).
    pub fn run(&self, mode: &str, ns: &str, seconds: f64, enclave: Option<&Path>) -> PeerReport {
        let out = Command::new(&self.exe)
            .args([mode, ns, &seconds.to_string()])
            .env("CYCLONEDDS_URI", Self::config(enclave))
            .output()
            .expect("secure_peer");
        let line = String::from_utf8_lossy(&out.stdout).trim().to_string();
        let field = |k: &str| {
            line.split_whitespace()
                .find_map(|kv| kv.strip_prefix(&format!("{k}=")))
                .unwrap_or("")
                .to_string()
        };
        let num = |k: &str| field(k).parse::<u64>().unwrap_or(0);
        PeerReport {
            discovered: num("discovered"),
            received: num("received"),
            published: num("published"),
            topics: field("topics"),
            line,
        }
    }
}
