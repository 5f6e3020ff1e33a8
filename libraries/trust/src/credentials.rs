//! A swarm's credentials: its own certificate authority and one certificate and key per
//! identity, the identity as the certificate's common name.
//!
//! ```text
//! <dir>/ca.pem            the swarm CA's certificate: what every identity trusts, and only it
//! <dir>/<name>.pem        the certificate of identity <name> (world, agent-0, …, learner,
//!                         launcher, router), common name <name>
//! <dir>/<name>.key.pem    its private key, readable by its owner only
//! <dir>/<name>.json5      its Zenoh configuration (crate::zenoh_config), where `swarmbridge
//!                         certs` writes them
//! ```
//!
//! The CA's own key is never written: a swarm that needs another identity gets new credentials,
//! which are cheap, rather than a CA key lying around to mint more.

use std::io::Write;
use std::path::{Path, PathBuf};

use rcgen::{
    BasicConstraints, CertificateParams, DistinguishedName, DnType, ExtendedKeyUsagePurpose, IsCa,
    Issuer, KeyPair, KeyUsagePurpose,
};

use crate::identity::Identity;

/// Why credentials could not be made or found.
#[derive(Debug, thiserror::Error)]
pub enum TrustError {
    /// The certificate generator failed.
    #[error("generating a certificate: {0}")]
    Certificate(#[from] rcgen::Error),
    /// A file could not be written or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A credentials directory lacks a file it must have.
    #[error("{0} is missing: not a credentials directory made by `swarmbridge certs`")]
    Missing(PathBuf),
}

/// A directory of credentials.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Credentials {
    dir: PathBuf,
}

impl Credentials {
    /// Makes a new swarm CA in `dir` (created if needed) and a certificate and key for each of
    /// `identities`, valid for the names `hosts` as well as `localhost` and `127.0.0.1`.
    pub fn generate(
        dir: &Path,
        identities: &[Identity],
        hosts: &[String],
    ) -> Result<Self, TrustError> {
        std::fs::create_dir_all(dir).map_err(|source| TrustError::Io {
            path: dir.to_owned(),
            source,
        })?;
        let credentials = Self {
            dir: dir.to_owned(),
        };
        let ca_key = KeyPair::generate()?;
        let mut ca = CertificateParams::default();
        ca.is_ca = IsCa::Ca(BasicConstraints::Constrained(0));
        ca.distinguished_name = name("swarmbridge swarm CA");
        ca.key_usages = vec![KeyUsagePurpose::KeyCertSign, KeyUsagePurpose::CrlSign];
        let ca_certificate = ca.self_signed(&ca_key)?;
        write(&credentials.ca(), ca_certificate.pem().as_bytes())?;
        let issuer = Issuer::new(ca, ca_key);
        let mut names = vec!["localhost".to_owned(), "127.0.0.1".to_owned()];
        names.extend(hosts.iter().cloned());
        for &identity in identities {
            let key = KeyPair::generate()?;
            let mut params = CertificateParams::new(names.clone())?;
            params.distinguished_name = name(&identity.name());
            params.key_usages = vec![
                KeyUsagePurpose::DigitalSignature,
                KeyUsagePurpose::KeyEncipherment,
            ];
            // Every process is a TLS server (it listens) and a client (it connects).
            params.extended_key_usages = vec![
                ExtendedKeyUsagePurpose::ServerAuth,
                ExtendedKeyUsagePurpose::ClientAuth,
            ];
            let certificate = params.signed_by(&key, &issuer)?;
            write(
                &credentials.certificate(identity),
                certificate.pem().as_bytes(),
            )?;
            write_secret(&credentials.key(identity), key.serialize_pem().as_bytes())?;
        }
        Ok(credentials)
    }

    /// Credentials that are to be in `dir` (not checked): for configurations that name the files
    /// where a deployment will keep them.
    pub fn expected_in(dir: &Path) -> Self {
        Self {
            dir: dir.to_owned(),
        }
    }

    /// The credentials in `dir`, which must hold a CA certificate.
    pub fn open(dir: &Path) -> Result<Self, TrustError> {
        let credentials = Self {
            dir: dir.to_owned(),
        };
        if !credentials.ca().is_file() {
            return Err(TrustError::Missing(credentials.ca()));
        }
        Ok(credentials)
    }

    /// The directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The swarm CA's certificate.
    pub fn ca(&self) -> PathBuf {
        self.dir.join("ca.pem")
    }

    /// `identity`'s certificate.
    pub fn certificate(&self, identity: Identity) -> PathBuf {
        self.dir.join(format!("{}.pem", identity.name()))
    }

    /// `identity`'s private key.
    pub fn key(&self, identity: Identity) -> PathBuf {
        self.dir.join(format!("{}.key.pem", identity.name()))
    }
}

fn name(common_name: &str) -> DistinguishedName {
    let mut dn = DistinguishedName::new();
    dn.push(DnType::CommonName, common_name);
    dn
}

/// Writes a file anyone may read, replacing it.
fn write(path: &Path, bytes: &[u8]) -> Result<(), TrustError> {
    replace(path, bytes, 0o644)
}

/// Writes a file readable by its owner only, replacing it.
pub(crate) fn write_secret(path: &Path, bytes: &[u8]) -> Result<(), TrustError> {
    replace(path, bytes, 0o600)
}

fn replace(path: &Path, bytes: &[u8], mode: u32) -> Result<(), TrustError> {
    use std::os::unix::fs::OpenOptionsExt;
    let failed = |source| TrustError::Io {
        path: path.to_owned(),
        source,
    };
    // A file that exists keeps its mode when opened: remove it first, so that a secret is never
    // left readable by others.
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(failed(e)),
        _ => {}
    }
    let mut file = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(mode)
        .open(path)
        .map_err(failed)?;
    file.write_all(bytes).map_err(failed)
}

#[cfg(test)]
mod tests {
    use std::os::unix::fs::PermissionsExt;

    use super::*;
    use swarmbridge_protocol::keys::Role;

    fn mode(path: &Path) -> u32 {
        std::fs::metadata(path).unwrap().permissions().mode() & 0o777
    }

    /// Every private key is readable by its owner only, also where a stale key file readable by
    /// anyone stood before; no CA key is left behind. (Certificates are public, written 0644
    /// less the umask, which a test cannot assume.)
    #[test]
    fn keys_are_private_and_the_ca_key_is_not_kept() {
        let dir = std::env::temp_dir().join(format!("sb-credentials-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let stale = Identity::Role(Role::Agent(0));
        let stale_key = Credentials::expected_in(&dir).key(stale);
        std::fs::write(&stale_key, b"stale").unwrap();
        std::fs::set_permissions(&stale_key, std::fs::Permissions::from_mode(0o644)).unwrap();
        // The negative control: rewriting a file in place keeps its mode, which is why
        // `write_secret` removes it first.
        std::fs::write(&stale_key, b"still stale").unwrap();
        assert_eq!(mode(&stale_key), 0o644, "an in-place write keeps the mode");

        let identities = Identity::all(2);
        let credentials = Credentials::generate(&dir, &identities, &[]).unwrap();
        for &identity in &identities {
            assert_eq!(mode(&credentials.key(identity)), 0o600, "{identity:?}");
            assert!(credentials.certificate(identity).is_file(), "{identity:?}");
        }
        assert_ne!(std::fs::read(&stale_key).unwrap(), b"still stale");
        assert!(credentials.ca().is_file());
        let mut files: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        files.sort();
        let keys = files.iter().filter(|f| f.ends_with(".key.pem")).count();
        assert_eq!(
            keys,
            identities.len(),
            "one key per identity and none else: {files:?}"
        );
        assert!(!files.iter().any(|f| f.starts_with("ca.key")), "{files:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
