//! The one declaration of a message. [`message!`](crate::message) takes a struct's
//! doc, optional iceoryx2 type name and fields (with their docs and how each crosses a
//! host boundary) and emits everything that used to be restated by hand: the
//! `#[repr(C)]` struct, its `ZeroCopySend` marker (with the `iceoryx2` feature), its
//! [`TypeLayout`] for `hil contract --json` and the C header, and its [`WireCodec`].
//!
//! ```
//! ipc_types::message! {
//!     /// A sample.
//!     #[type_name("example::Sample")]
//!     pub struct Sample {
//!         pub seq: u64,
//!         /// When it was sent.
//!         pub stamp_ns: u64 as stamp,
//!         pub dof: u32 as dof,
//!         pub _reserved: u32,
//!         pub q: ipc_types::Joints as lanes,
//!     }
//! }
//! use ipc_types::declare::Message;
//! assert_eq!(Sample::layout().size, 8 + 8 + 4 + 4 + 8 * ipc_types::MAX_DOF);
//! ```
//!
//! A field's wire kind, after `as`: `stamp` (a `CLOCK_MONOTONIC` stamp, which a
//! transport may translate to the receiver's clock), `dof` (the joint count: the lanes
//! of every later `lanes` field in use), `lanes` (a [`crate::Joints`] of which only `dof`
//! lanes are used). Without one, a field is its type's own codec (numbers, arrays and
//! nested messages).

use crate::codec::WireCodec;
use crate::layout::{FieldType, TypeLayout};

/// A declared message (or a struct nested in one).
pub trait Message: Copy + Default + WireCodec + FieldType + 'static {
    /// The Rust name (`State`).
    const NAME: &'static str;
    /// The iceoryx2 type name a port declares; `None` for a struct that only travels
    /// inside a payload.
    const TYPE_NAME: Option<&'static str>;
    /// Its doc lines.
    const DOC: &'static [&'static str];
    /// Size, alignment and every field's offset, read off the struct.
    fn layout() -> TypeLayout;
}

/// Declares a message once: see the [module](crate::declare) docs.
#[macro_export]
macro_rules! message {
    (
        $(#[doc = $doc:literal])*
        $(#[derive($($derive:path),+ $(,)?)])?
        $(#[type_name($type_name:literal)])?
        pub struct $name:ident {
            $(
                $(#[doc = $fdoc:literal])*
                pub $field:ident : $ty:ty $(as $kind:ident)?
            ),+ $(,)?
        }
    ) => {
        $(#[doc = $doc])*
        #[derive(Debug, Clone, Copy, Default, PartialEq $($(, $derive)+)?)]
        #[repr(C)]
        pub struct $name {
            $( $(#[doc = $fdoc])* pub $field: $ty, )+
        }

        $crate::__zero_copy_send!($name, [$($type_name)?], [$($ty),+]);

        impl $crate::layout::FieldType for $name {
            const TYPE: &'static str = stringify!($name);
        }

        impl $crate::declare::Message for $name {
            const NAME: &'static str = stringify!($name);
            const TYPE_NAME: Option<&'static str> = $crate::__type_name!($($type_name)?);
            const DOC: &'static [&'static str] = &[$($doc),*];
            fn layout() -> $crate::layout::TypeLayout {
                $crate::layout::TypeLayout::of::<Self>(vec![$(
                    $crate::layout::FieldLayout::of::<$ty>(
                        stringify!($field),
                        ::std::mem::offset_of!($name, $field),
                        &[$($fdoc),*],
                    ),
                )+])
            }
        }

        impl $crate::codec::WireCodec for $name {
            #[allow(unused_mut, unused_assignments, unused_variables)]
            fn write_to<W: $crate::codec::WireWrite + ?Sized>(&self, w: &mut W) {
                let mut lanes_used = $crate::MAX_DOF as u32;
                $( $crate::__write_field!(w, lanes_used, self.$field $(, $kind)?); )+
            }

            #[allow(unused_mut, unused_assignments, unused_variables)]
            fn read_from<R: $crate::codec::WireRead + ?Sized>(
                r: &mut R,
            ) -> ::std::result::Result<Self, $crate::codec::WireError> {
                let mut lanes_used = $crate::MAX_DOF as u32;
                $( let $field: $ty = $crate::__read_field!(r, lanes_used, $ty $(, $kind)?); )+
                Ok($name { $($field),+ })
            }
        }
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __type_name {
    () => {
        None
    };
    ($type_name:literal) => {
        Some($type_name)
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __write_field {
    ($w:ident, $lanes:ident, $v:expr) => {
        $crate::codec::WireCodec::write_to(&$v, &mut *$w)
    };
    ($w:ident, $lanes:ident, $v:expr, stamp) => {
        $crate::codec::WireWrite::stamp(&mut *$w, $v)
    };
    ($w:ident, $lanes:ident, $v:expr, dof) => {{
        $lanes = $v;
        $crate::codec::WireWrite::u32(&mut *$w, $v)
    }};
    ($w:ident, $lanes:ident, $v:expr, lanes) => {
        $crate::codec::WireWrite::lanes(&mut *$w, &$v, $lanes)
    };
}

#[doc(hidden)]
#[macro_export]
macro_rules! __read_field {
    ($r:ident, $lanes:ident, $ty:ty) => {
        <$ty as $crate::codec::WireCodec>::read_from(&mut *$r)?
    };
    ($r:ident, $lanes:ident, $ty:ty, stamp) => {
        $crate::codec::WireRead::stamp(&mut *$r)?
    };
    ($r:ident, $lanes:ident, $ty:ty, dof) => {{
        let dof = $crate::codec::WireRead::u32(&mut *$r)?;
        $lanes = dof;
        dof
    }};
    ($r:ident, $lanes:ident, $ty:ty, lanes) => {
        $crate::codec::WireRead::lanes(&mut *$r, $lanes)?
    };
}

/// The `ZeroCopySend` marker of a declared struct, as the iceoryx2 derive would write
/// it: the struct is `#[repr(C)]` and every field must be `ZeroCopySend` itself.
#[cfg(feature = "iceoryx2")]
#[doc(hidden)]
#[macro_export]
macro_rules! __zero_copy_send {
    ($name:ty, [$($type_name:literal)?], [$($ty:ty),+]) => {
        // SAFETY: `#[repr(C)]`, self-contained and without pointers: every field is
        // `ZeroCopySend` (checked below); a type name is unique to its struct.
        unsafe impl $crate::ZeroCopySend for $name {
            $(
                unsafe fn type_name() -> &'static str {
                    $type_name
                }
            )?
        }
        const _: fn() = || {
            fn is_zero_copy_send<T: $crate::ZeroCopySend>() {}
            $( is_zero_copy_send::<$ty>(); )+
        };
    };
}

/// Without the `iceoryx2` feature there is no marker to implement.
#[cfg(not(feature = "iceoryx2"))]
#[doc(hidden)]
#[macro_export]
macro_rules! __zero_copy_send {
    ($($any:tt)*) => {};
}
