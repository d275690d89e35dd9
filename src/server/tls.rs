//! TLS for the server: a certificate chain and its private key (PEM files) made into a rustls
//! acceptor (ring's provider, TLS 1.2 and 1.3, ALPN `h2` as gRPC clients require).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use tokio_rustls::rustls::pki_types::pem::PemObject;
use tokio_rustls::rustls::pki_types::{CertificateDer, PrivateKeyDer};
use tokio_rustls::rustls::{self, ServerConfig};
use tokio_rustls::TlsAcceptor;

use super::StartError;

/// The server's certificate and key files.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TlsFiles {
    /// The certificate chain, PEM (the server's certificate first).
    pub cert: PathBuf,
    /// Its private key, PEM (PKCS#8, PKCS#1 or SEC1).
    pub key: PathBuf,
}

fn read(path: &Path, what: &str) -> Result<Vec<u8>, StartError> {
    std::fs::read(path).map_err(|e| StartError(format!("cannot read the TLS {what} {}: {e}", path.display())))
}

/// The acceptor for `files`; every failure names the file and what is wrong with it.
pub fn acceptor(files: &TlsFiles) -> Result<TlsAcceptor, StartError> {
    let cert_pem = read(&files.cert, "certificate")?;
    let key_pem = read(&files.key, "key")?;
    let certs: Vec<CertificateDer<'static>> = CertificateDer::pem_slice_iter(&cert_pem)
        .collect::<Result<_, _>>()
        .map_err(|e| {
            StartError(format!(
                "--tls-cert {}: not a PEM certificate: {e}",
                files.cert.display()
            ))
        })?;
    if certs.is_empty() {
        return Err(StartError(format!(
            "--tls-cert {}: no CERTIFICATE block in the file",
            files.cert.display()
        )));
    }
    let key = PrivateKeyDer::from_pem_slice(&key_pem)
        .map_err(|e| StartError(format!("--tls-key {}: not a PEM private key: {e}", files.key.display())))?;
    // ring builds with a C compiler alone (aws-lc-rs needs cmake); rustls deprecates its
    // provider only because it has no post-quantum key exchange
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let mut config = ServerConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .map_err(|e| StartError(format!("TLS: {e}")))?
        .with_no_client_auth()
        .with_single_cert(certs, key)
        .map_err(|e| {
            StartError(format!(
                "--tls-cert {} / --tls-key {}: {e} (does the key belong to the certificate?)",
                files.cert.display(),
                files.key.display()
            ))
        })?;
    config.alpn_protocols = vec![b"h2".to_vec()];
    Ok(TlsAcceptor::from(Arc::new(config)))
}
