//! What the flow refuses, and why; `web` gives each its HTTP status.

/// Every way a step of the flow can fail.
#[derive(Debug, thiserror::Error)]
pub enum FlowError {
    /// No such study or participant.
    #[error("{0}")]
    NotFound(String),
    /// The token is missing or not this participant's.
    #[error("the participant's token is required")]
    Unauthorized,
    /// The study does not take new participants.
    #[error("{0}")]
    Closed(String),
    /// The step does not fit the participant's place in the study.
    #[error("{0}")]
    OutOfTurn(String),
    /// A readable request with values the study does not take.
    #[error("{0}")]
    Invalid(String),
    /// Not possible yet: the robots are still training.
    #[error("{0}")]
    NotReady(String),
    /// More writes are waiting than the writer takes; nothing was written.
    #[error("the server is busy: nothing was stored, try again shortly")]
    Busy,
    /// Our fault: a failed read or write, or a stored value that cannot occur.
    #[error("internal error")]
    Internal(#[from] anyhow::Error),
}

impl From<sqlx::Error> for FlowError {
    fn from(e: sqlx::Error) -> Self {
        match e {
            // The writer's queue is full (`db::writer::QUEUE_CAPACITY`).
            sqlx::Error::PoolTimedOut => FlowError::Busy,
            e => FlowError::Internal(e.into()),
        }
    }
}
