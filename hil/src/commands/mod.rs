pub mod bench;
pub mod clean;
pub mod compare;
pub mod inspect;
pub mod run;
pub mod soak;
