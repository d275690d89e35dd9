//! The errors of a request: a gRPC status code and a message, sent back in-band as the
//! response's `error` (a `google.rpc.Status`); the stream and the world go on.

use tonic::Code;

use crate::error::GimbalError;

/// A request that failed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RpcError {
    /// The gRPC (google.rpc) code.
    pub code: Code,
    /// What went wrong, naming the field.
    pub message: String,
}

/// The result of handling a request.
pub type RpcResult<T> = std::result::Result<T, RpcError>;

impl RpcError {
    /// A new error.
    pub fn new(code: Code, message: impl Into<String>) -> Self {
        Self {
            code,
            message: message.into(),
        }
    }
    /// `INVALID_ARGUMENT`: the request itself is wrong (shape, dtype, value, unknown key).
    pub fn invalid(message: impl Into<String>) -> Self {
        Self::new(Code::InvalidArgument, message)
    }
    /// `FAILED_PRECONDITION`: right request, wrong moment (not joined, env needs a reset).
    pub fn precondition(message: impl Into<String>) -> Self {
        Self::new(Code::FailedPrecondition, message)
    }
    /// The google.rpc.Status of this error.
    pub fn to_status(&self) -> super::proto::google::rpc::Status {
        super::proto::google::rpc::Status {
            code: self.code as i32,
            message: self.message.clone(),
            details: Vec::new(),
        }
    }
}

impl From<GimbalError> for RpcError {
    fn from(e: GimbalError) -> Self {
        match &e {
            GimbalError::Ended { env } => Self::precondition(format!(
                "env {env} has ended (autoreset_mode DISABLED): send a Reset whose `reset_mask` setting \
                 covers it before stepping"
            )),
            GimbalError::InvalidConfig { .. } | GimbalError::NonFinite { .. } | GimbalError::Shape { .. } => {
                Self::invalid(e.to_string())
            }
            GimbalError::Singular { .. } => Self::new(Code::Internal, e.to_string()),
            GimbalError::Interrupted => Self::new(Code::Cancelled, e.to_string()),
        }
    }
}

impl std::fmt::Display for RpcError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}: {}", self.code, self.message)
    }
}
