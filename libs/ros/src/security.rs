//! DDS Security (SROS2 enclaves) from the ROS 2 environment, as rcl reads it (decision 0022).
//!
//! * `ROS_SECURITY_ENABLE`: `true` switches security on (anything else: off).
//! * `ROS_SECURITY_STRATEGY`: `Enforce` refuses to start without a complete, valid enclave; any
//!   other value is permissive: with the enclave missing the node warns (stderr and `/rosout`) and
//!   runs unsecured.
//! * `ROS_SECURITY_KEYSTORE`: the keystore (`scripts/keystore.sh create`).
//! * the enclave: `ROS_SECURITY_ENCLAVE_OVERRIDE`, else `--ros-args --enclave NAME`, else `/`; its
//!   files are in `<keystore>/enclaves/<NAME>`.
//!
//! Before the participant is made the six files are checked with openssl, so that a broken one is
//! refused with its path and what is wrong (expired, signed by another CA, tampered); the DDS
//! library then checks them again (and the grant against the certificate subject). The security
//! events rustdds logs while running (a remote writer whose permissions do not allow its topic, a
//! failed handshake) are counted here ([`SecurityEvents`]) and reported on `/diagnostics`.

use openssl::pkcs7::{Pkcs7, Pkcs7Flags};
use openssl::pkey::PKey;
use openssl::stack::Stack;
use openssl::x509::store::X509StoreBuilder;
use openssl::x509::X509;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

/// The six files of an SROS2 enclave (the names rmw_dds_common looks for).
pub const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Strategy {
    Enforce,
    Permissive,
}

/// A security setting that cannot be used; each names the variable, the enclave or the file.
#[derive(Debug, thiserror::Error)]
pub enum SecurityError {
    #[error("ROS_SECURITY_ENABLE=true with ROS_SECURITY_STRATEGY=Enforce, but ROS_SECURITY_KEYSTORE is not set")]
    NoKeystore,
    #[error("enclave '{0}': an enclave name is absolute (starts with /), e.g. /elbow/plant_sim")]
    EnclaveName(String),
    #[error("enclave '{enclave}': no folder {} in the keystore (ROS_SECURITY_STRATEGY=Enforce)", dir.display())]
    NoEnclave { enclave: String, dir: PathBuf },
    /// A file of the enclave is missing or wrong: `what` says how.
    #[error("DDS security file {}: {what}", file.display())]
    File { file: PathBuf, what: String },
    /// The DDS library refused the enclave (its reason; the files passed the checks here).
    #[error("DDS security: the participant with enclave {} was refused: {detail}", dir.display())]
    Participant { dir: PathBuf, detail: String },
}

impl SecurityError {
    fn file(file: &Path, what: impl Into<String>) -> Self {
        SecurityError::File {
            file: file.to_path_buf(),
            what: what.into(),
        }
    }
}

/// The `ROS_SECURITY_*` variables.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SecurityEnv {
    pub enabled: bool,
    pub strategy: Strategy,
    pub keystore: Option<PathBuf>,
    pub enclave_override: Option<String>,
}

impl SecurityEnv {
    /// Security off (what an unset environment gives).
    pub fn off() -> Self {
        Self {
            enabled: false,
            strategy: Strategy::Permissive,
            keystore: None,
            enclave_override: None,
        }
    }

    pub fn from_env() -> Self {
        Self::from_lookup(|k| std::env::var(k).ok())
    }

    /// rcl's reading: `ROS_SECURITY_ENABLE` must be exactly `true`, the strategy exactly
    /// `Enforce`; empty values count as unset.
    pub fn from_lookup(get: impl Fn(&str) -> Option<String>) -> Self {
        let get = |k: &str| get(k).filter(|v| !v.is_empty());
        Self {
            enabled: get("ROS_SECURITY_ENABLE").as_deref() == Some("true"),
            strategy: if get("ROS_SECURITY_STRATEGY").as_deref() == Some("Enforce") {
                Strategy::Enforce
            } else {
                Strategy::Permissive
            },
            keystore: get("ROS_SECURITY_KEYSTORE").map(PathBuf::from),
            enclave_override: get("ROS_SECURITY_ENCLAVE_OVERRIDE"),
        }
    }

    /// The enclave name: the override, else `--enclave`, else `/`.
    pub fn enclave_name(&self, enclave_arg: Option<&str>) -> String {
        self.enclave_override
            .clone()
            .or_else(|| enclave_arg.map(str::to_string))
            .unwrap_or_else(|| "/".to_string())
    }

    /// What the node runs with: off, secured with a checked enclave, or (permissive, enclave
    /// missing) unsecured with a warning. Enforce without a complete, valid enclave and a present
    /// but broken file in either strategy are errors.
    pub fn resolve(&self, enclave_arg: Option<&str>) -> Result<Security, SecurityError> {
        if !self.enabled {
            return Ok(Security::Off);
        }
        let enclave = self.enclave_name(enclave_arg);
        if !enclave.starts_with('/') {
            return Err(SecurityError::EnclaveName(enclave));
        }
        let enforce = self.strategy == Strategy::Enforce;
        let unsecured = |why: String| {
            Ok(Security::Unsecured {
                enclave: enclave.clone(),
                warning: format!("{why}; ROS_SECURITY_STRATEGY is not Enforce: running UNSECURED"),
            })
        };
        let Some(keystore) = &self.keystore else {
            return if enforce {
                Err(SecurityError::NoKeystore)
            } else {
                unsecured("ROS_SECURITY_ENABLE=true but ROS_SECURITY_KEYSTORE is not set".into())
            };
        };
        let dir = keystore
            .join("enclaves")
            .join(enclave.trim_start_matches('/'));
        if !dir.is_dir() {
            return if enforce {
                Err(SecurityError::NoEnclave { enclave, dir })
            } else {
                unsecured(format!("enclave '{enclave}': no folder {}", dir.display()))
            };
        }
        let missing: Vec<_> = ENCLAVE_FILES
            .iter()
            .map(|f| dir.join(f))
            .filter(|p| !p.is_file())
            .collect();
        if let Some(first) = missing.first() {
            if enforce {
                return Err(SecurityError::file(
                    first,
                    format!("missing (an enclave holds {})", ENCLAVE_FILES.join(", ")),
                ));
            }
            let names: Vec<_> = missing.iter().map(|p| p.display().to_string()).collect();
            return unsecured(format!("enclave '{enclave}': missing {}", names.join(", ")));
        }
        check_enclave(&dir)?;
        Ok(Security::Secured { enclave, dir })
    }
}

/// What a participant runs with.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Security {
    /// `ROS_SECURITY_ENABLE` is not `true`.
    Off,
    /// Asked for, but the enclave is missing and the strategy is permissive.
    Unsecured {
        enclave: String,
        warning: String,
    },
    Secured {
        enclave: String,
        dir: PathBuf,
    },
}

impl Security {
    pub fn is_secured(&self) -> bool {
        matches!(self, Security::Secured { .. })
    }

    /// rustdds' configuration for the enclave (files by the SROS2 names; the key is not encrypted).
    pub fn config_files(&self) -> Option<rustdds::DomainParticipantSecurityConfigFiles> {
        match self {
            Security::Secured { dir, .. } => Some(
                rustdds::DomainParticipantSecurityConfigFiles::with_ros_default_names(
                    dir,
                    String::new(),
                ),
            ),
            _ => None,
        }
    }
}

/// The enclave's files, checked as the DDS plugins will: certificates in their validity and
/// issued by the identity CA, a PKCS#8 key matching the certificate, both documents S/MIME signed
/// by the permissions CA and unchanged since.
pub fn check_enclave(dir: &Path) -> Result<(), SecurityError> {
    let path = |f: &str| dir.join(f);
    let identity_ca = read_cert(&path("identity_ca.cert.pem"))?;
    let permissions_ca = read_cert(&path("permissions_ca.cert.pem"))?;
    let cert_path = path("cert.pem");
    let cert = read_cert(&cert_path)?;
    let ca_key = identity_ca.public_key().map_err(|e| {
        SecurityError::file(
            &path("identity_ca.cert.pem"),
            format!("no usable public key: {e}"),
        )
    })?;
    if !cert.verify(&ca_key).unwrap_or(false) {
        return Err(SecurityError::file(
            &cert_path,
            "not issued by the identity CA of this enclave (identity_ca.cert.pem)",
        ));
    }
    let key_path = path("key.pem");
    let key_pem = read(&key_path)?;
    if !String::from_utf8_lossy(&key_pem).contains("-----BEGIN PRIVATE KEY-----") {
        return Err(SecurityError::file(
            &key_path,
            "not an unencrypted PKCS#8 private key (BEGIN PRIVATE KEY): convert it with `openssl pkcs8 -topk8 -nocrypt`",
        ));
    }
    let key = PKey::private_key_from_pem(&key_pem)
        .map_err(|e| SecurityError::file(&key_path, format!("not a readable private key: {e}")))?;
    let matches = cert
        .public_key()
        .map(|p| p.public_eq(&key))
        .unwrap_or(false);
    if !matches {
        return Err(SecurityError::file(
            &key_path,
            "does not belong to the certificate cert.pem",
        ));
    }
    check_signed(&path("governance.p7s"), &permissions_ca)?;
    check_signed(&path("permissions.p7s"), &permissions_ca)?;
    Ok(())
}

fn read(p: &Path) -> Result<Vec<u8>, SecurityError> {
    std::fs::read(p).map_err(|e| SecurityError::file(p, format!("cannot read: {e}")))
}

fn read_cert(p: &Path) -> Result<X509, SecurityError> {
    let c = X509::from_pem(&read(p)?)
        .map_err(|e| SecurityError::file(p, format!("not a PEM X.509 certificate: {e}")))?;
    let now = openssl::asn1::Asn1Time::days_from_now(0)
        .map_err(|e| SecurityError::file(p, format!("cannot read the clock: {e}")))?;
    if c.not_after() < now {
        return Err(SecurityError::file(
            p,
            format!("certificate expired on {}", c.not_after()),
        ));
    }
    if c.not_before() > now {
        return Err(SecurityError::file(
            p,
            format!("certificate not valid before {}", c.not_before()),
        ));
    }
    Ok(c)
}

/// An S/MIME document (text/plain part) signed by `ca`, content unchanged.
fn check_signed(p: &Path, ca: &X509) -> Result<(), SecurityError> {
    let bytes = read(p)?;
    let (pkcs7, content) = Pkcs7::from_smime(&bytes).map_err(|e| {
        SecurityError::file(
            p,
            format!("not an S/MIME signed document (`openssl smime -sign -text`): {e}"),
        )
    })?;
    let Some(content) = content else {
        return Err(SecurityError::file(
            p,
            "S/MIME without the signed text part (sign with `openssl smime -sign -text`)",
        ));
    };
    let mut store =
        X509StoreBuilder::new().map_err(|e| SecurityError::file(p, format!("openssl: {e}")))?;
    store
        .add_cert(ca.clone())
        .map_err(|e| SecurityError::file(p, format!("openssl: {e}")))?;
    let store = store.build();
    let none = Stack::new().map_err(|e| SecurityError::file(p, format!("openssl: {e}")))?;
    let mut out = Vec::new();
    pkcs7
        .verify(
            &none,
            &store,
            Some(&content),
            Some(&mut out),
            Pkcs7Flags::TEXT,
        )
        .map_err(|e| {
            let reason = e.to_string();
            let what = if reason.contains("digest failure") || reason.contains("signature failure")
            {
                "signature does not match the content: the document was changed after it was signed"
            } else if reason.contains("certificate verify error")
                || reason.contains("unable to get local issuer")
            {
                "not signed by the permissions CA of this enclave (permissions_ca.cert.pem)"
            } else {
                "signature not valid"
            };
            SecurityError::file(p, format!("{what} ({reason})"))
        })?;
    Ok(())
}

/// Security events of this process, counted from the DDS library's log (rustdds reports them only
/// there): remote endpoints refused by access control, per topic.
pub struct SecurityEvents {
    refused_writers: AtomicU64,
    refused_readers: AtomicU64,
    last_topic: Mutex<String>,
}

static EVENTS: SecurityEvents = SecurityEvents {
    refused_writers: AtomicU64::new(0),
    refused_readers: AtomicU64::new(0),
    last_topic: Mutex::new(String::new()),
};

impl SecurityEvents {
    pub fn global() -> &'static SecurityEvents {
        &EVENTS
    }
    pub fn refused_writers(&self) -> u64 {
        self.refused_writers.load(Ordering::Relaxed)
    }
    pub fn refused_readers(&self) -> u64 {
        self.refused_readers.load(Ordering::Relaxed)
    }
    pub fn last_refused_topic(&self) -> String {
        self.last_topic
            .lock()
            .map(|t| t.clone())
            .unwrap_or_default()
    }

    /// Looks at one log line of the DDS library; returns the topic when it reports a refused
    /// remote endpoint.
    pub fn observe(&self, target: &str, msg: &str) -> Option<String> {
        if !target.starts_with("rustdds") || !msg.contains("Access control check did not pass") {
            return None;
        }
        let topic = msg
            .split("topic ")
            .nth(1)
            .map(|t| t.trim_end_matches(". Rejecting.").trim().to_string())
            .unwrap_or_default();
        if msg.contains("to publish") {
            self.refused_writers.fetch_add(1, Ordering::Relaxed);
        } else if msg.contains("to read") {
            self.refused_readers.fetch_add(1, Ordering::Relaxed);
        } else {
            return None;
        }
        if let Ok(mut t) = self.last_topic.lock() {
            t.clone_from(&topic);
        }
        Some(topic)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(vars: &[(&str, &str)]) -> SecurityEnv {
        let vars: Vec<(String, String)> = vars
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        SecurityEnv::from_lookup(|k| vars.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone()))
    }

    #[test]
    fn variables_as_rcl_reads_them() {
        assert_eq!(env(&[]), SecurityEnv::off());
        assert!(!env(&[("ROS_SECURITY_ENABLE", "1")]).enabled);
        assert!(!env(&[("ROS_SECURITY_ENABLE", "True")]).enabled);
        let e = env(&[
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "Enforce"),
            ("ROS_SECURITY_KEYSTORE", "/ks"),
        ]);
        assert!(e.enabled);
        assert_eq!(e.strategy, Strategy::Enforce);
        assert_eq!(e.keystore.as_deref(), Some(Path::new("/ks")));
        // anything but exactly Enforce is permissive
        for s in ["enforce", "Permissive", "", "x"] {
            assert_eq!(
                env(&[("ROS_SECURITY_STRATEGY", s)]).strategy,
                Strategy::Permissive
            );
        }
        // the enclave: override, else --enclave, else /
        assert_eq!(e.enclave_name(None), "/");
        assert_eq!(e.enclave_name(Some("/elbow/plant_sim")), "/elbow/plant_sim");
        let o = env(&[("ROS_SECURITY_ENCLAVE_OVERRIDE", "/observer")]);
        assert_eq!(o.enclave_name(Some("/elbow/plant_sim")), "/observer");
        assert_eq!(env(&[]).resolve(Some("/x")).unwrap(), Security::Off);
    }

    #[test]
    fn enforce_refuses_and_permissive_warns_when_the_enclave_is_missing() {
        let ks = std::env::temp_dir().join(format!("limbact-sec-unit-{}", std::process::id()));
        let dir = ks.join("enclaves/elbow/plant_sim");
        std::fs::create_dir_all(&dir).unwrap();
        let ks_s = ks.display().to_string();
        let enforce = env(&[
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "Enforce"),
            ("ROS_SECURITY_KEYSTORE", &ks_s),
        ]);
        let permissive = SecurityEnv {
            strategy: Strategy::Permissive,
            ..enforce.clone()
        };
        // no keystore variable
        let no_ks = SecurityEnv {
            keystore: None,
            ..enforce.clone()
        };
        assert!(matches!(
            no_ks.resolve(None),
            Err(SecurityError::NoKeystore)
        ));
        // no enclave folder
        let e = enforce.resolve(Some("/elbow/nobody")).unwrap_err();
        assert!(e.to_string().contains("elbow/nobody"), "{e}");
        match permissive.resolve(Some("/elbow/nobody")).unwrap() {
            Security::Unsecured { warning, .. } => {
                assert!(warning.contains("UNSECURED"), "{warning}")
            }
            other => panic!("{other:?}"),
        }
        // a folder without the files: the first one is named
        let e = enforce.resolve(Some("/elbow/plant_sim")).unwrap_err();
        assert!(
            e.to_string()
                .contains("plant_sim/identity_ca.cert.pem: missing"),
            "{e}"
        );
        // a broken file is refused in both strategies
        for f in ENCLAVE_FILES {
            std::fs::write(dir.join(f), "not a certificate").unwrap();
        }
        for s in [&enforce, &permissive] {
            let e = s.resolve(Some("/elbow/plant_sim")).unwrap_err();
            assert!(
                e.to_string()
                    .contains("identity_ca.cert.pem: not a PEM X.509 certificate"),
                "{e}"
            );
        }
        let _ = std::fs::remove_dir_all(&ks);
    }

    #[test]
    fn refused_remote_writers_are_counted_from_the_dds_log() {
        let ev = SecurityEvents {
            refused_writers: AtomicU64::new(0),
            refused_readers: AtomicU64::new(0),
            last_topic: Mutex::new(String::new()),
        };
        let line = "Access control check did not pass for authenticated participant GuidPrefix(01) to publish to topic rt/elbow/valve_command. Rejecting.";
        assert_eq!(
            ev.observe("rustdds::discovery::secure_discovery", line)
                .as_deref(),
            Some("rt/elbow/valve_command")
        );
        assert_eq!(ev.observe("limbact_ros", line), None);
        assert_eq!(ev.observe("rustdds::x", "something else"), None);
        assert_eq!(ev.refused_writers(), 1);
        assert_eq!(ev.refused_readers(), 0);
        assert_eq!(ev.last_refused_topic(), "rt/elbow/valve_command");
    }
}
