//! Errors that name the file (and, inside the message, the entity) they concern.

/// A file that could not be read into a model at all.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{file}: {message}")]
pub struct ImportError {
    /// The file as given.
    pub file: String,
    /// What is wrong, naming the entity where there is one.
    pub message: String,
}

/// The message of a caught panic.
pub fn panic_message(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Runs `f`, turning a panic into its message.
pub fn catch_panic<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).map_err(|p| panic_message(&*p))
}

/// Runs `f`, turning a panic (a bug) into the message the reports give for one:
/// "internal error (a bug, please report it): …".
pub fn catch_bug<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    catch_panic(f).map_err(|m| format!("internal error (a bug, please report it): {m}"))
}
