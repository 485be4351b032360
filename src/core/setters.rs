//! Owned setters for the crate's option structs, which are `#[non_exhaustive]` (a new option is
//! not a breaking change): `VarietyOptions::default().count(500).seed(7)`.

/// Writes, for each `field: Type`, a method `fn field(self, field: Type) -> Self` that sets it.
macro_rules! setters {
    ($options:ty { $($field:ident: $ty:ty),* $(,)? }) => {
        impl $options {
            $(
                #[doc = concat!("These options with `", stringify!($field), "` set (see the field).")]
                #[must_use]
                pub fn $field(mut self, $field: $ty) -> Self {
                    self.$field = $field;
                    self
                }
            )*
        }
    };
}
pub(crate) use setters;
