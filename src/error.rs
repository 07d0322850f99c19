//! Whose fault an error is: bad input the user can fix (a scene, a flag, a
//! file it names), which the CLI reports as one line with exit code 2, or
//! a failure of the program or the machine, exit code 1 with its chain.
//! Every library error a command returns answers through [`UserFault`], so
//! the CLI decides in one place (its `user()`), never per call site.

/// Whether fixing the input fixes the error.
pub trait UserFault {
    /// True when the user can fix it by changing the input (CLI exit code 2); false for a program
    /// or machine failure (exit code 1).
    fn is_user_error(&self) -> bool;
}
