pub mod bench;
pub mod compare;
pub mod inspect;
pub mod run;
pub mod soak;
