//! What a refused request gets: the HTTP status and a message ([`ApiError`]).

use crate::error::Error;

/// A request that cannot be served: the HTTP status and a message for the client.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("HTTP {status}: {message}")]
pub struct ApiError {
    /// HTTP status (4xx for the client's mistakes, 500 for the server's).
    pub status: u16,
    /// What is wrong.
    pub message: String,
}

impl ApiError {
    pub(crate) fn new(status: u16, message: impl Into<String>) -> Self {
        Self {
            status,
            message: message.into(),
        }
    }

    /// A body that is not the request's JSON (400).
    pub(crate) fn malformed(e: &serde_json::Error) -> Self {
        Self::new(400, format!("malformed body: {e}"))
    }

    /// The server's own failure (500) with `e`'s message.
    pub(crate) fn internal(e: impl std::fmt::Display) -> Self {
        Self::new(500, e.to_string())
    }
}

impl From<Error> for ApiError {
    fn from(e: Error) -> Self {
        Self::internal(e)
    }
}

/// `Result` of an API call.
pub type ApiResult<T> = std::result::Result<T, ApiError>;
