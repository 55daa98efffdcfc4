//! Typed port handles and port declarations.

use std::borrow::Cow;
use std::marker::PhantomData;

use crate::{Quantity, QuantityType};

/// Handle of an input port carrying quantity `Q`: an index into the component's input slice.
#[derive(Debug)]
pub struct In<Q>(usize, PhantomData<Q>);
/// Handle of an output port carrying quantity `Q`: an index into the component's output slice.
#[derive(Debug)]
pub struct Out<Q>(usize, PhantomData<Q>);

impl<Q> Clone for In<Q> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<Q> Copy for In<Q> {}
impl<Q> Clone for Out<Q> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<Q> Copy for Out<Q> {}

impl<Q: QuantityType> In<Q> {
    /// Handle of input number `index`.
    pub const fn new(index: usize) -> Self {
        In(index, PhantomData)
    }
    /// Index in the input slice.
    pub const fn index(self) -> usize {
        self.0
    }
    /// The quantity the handle carries.
    pub const fn quantity(self) -> Quantity {
        Q::Q
    }
}

impl<Q: QuantityType> Out<Q> {
    /// Handle of output number `index`.
    pub const fn new(index: usize) -> Self {
        Out(index, PhantomData)
    }
    /// Index in the output slice.
    pub const fn index(self) -> usize {
        self.0
    }
    /// The quantity the handle carries.
    pub const fn quantity(self) -> Quantity {
        Q::Q
    }
}

/// Declaration of an input port.
#[derive(Debug, Clone, PartialEq)]
pub struct InputPort {
    /// Port name, unique among the component's inputs.
    pub name: Cow<'static, str>,
    /// Quantity carried (the bus holds it in [`Quantity::bus_unit`]).
    pub quantity: Quantity,
    /// Value the input holds when it is optional and left unconnected, and before the first
    /// evaluation of its source.
    pub start: f64,
    /// An optional input may stay unconnected (it then holds `start`); every other input must
    /// be driven exactly once.
    pub optional: bool,
    /// One line: meaning, unit and sign convention.
    pub doc: Cow<'static, str>,
}

/// Declaration of an output port.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputPort {
    /// Port name, unique among the component's outputs.
    pub name: Cow<'static, str>,
    /// Quantity carried.
    pub quantity: Quantity,
    /// Value before the first evaluation (read by delayed connections in the first step).
    pub start: f64,
    /// Indices of the inputs this output depends on within the same step (direct feedthrough).
    /// An output with none depends on the state only.
    pub feedthrough: Vec<usize>,
    /// One line: meaning, unit and sign convention.
    pub doc: Cow<'static, str>,
}

/// Read-only view of a component's inputs for one evaluation: the values in port order.
#[derive(Clone, Copy)]
pub struct Inputs<'a>(pub &'a [f64]);

impl<'a> Inputs<'a> {
    /// Inputs given as values in port order.
    #[inline(always)]
    pub fn new(values: &'a [f64]) -> Self {
        Inputs(values)
    }

    /// Number of inputs.
    #[inline(always)]
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Whether there is no input.
    #[inline(always)]
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The value of input `port`, in its bus unit.
    #[inline(always)]
    pub fn get<Q>(&self, port: In<Q>) -> f64 {
        self.0[port.0]
    }

    /// The value of input number `index` (for components with dynamic port lists).
    #[inline(always)]
    pub fn at(&self, index: usize) -> f64 {
        self.0[index]
    }

    /// Input `port` read as a flag (`> 0.5`).
    #[inline(always)]
    pub fn flag<Q>(&self, port: In<Q>) -> bool {
        self.0[port.0] > 0.5
    }

    /// The first `N` inputs as a fixed-size view (`N` = the component's `input::COUNT`): one
    /// length check here, and none for the reads by port handle that follow (the handles are
    /// constants below `N`). Panics when there are fewer than `N` inputs, which the assembly
    /// never hands a component.
    #[inline(always)]
    pub fn fixed<const N: usize>(self) -> FixedInputs<'a, N> {
        match self.0.first_chunk::<N>() {
            Some(a) => FixedInputs(a),
            None => panic!("{} inputs given, {N} declared", self.0.len()),
        }
    }
}

/// [`Inputs`] as an array of the component's `N` ports (see [`Inputs::fixed`]).
#[derive(Clone, Copy)]
pub struct FixedInputs<'a, const N: usize>(pub &'a [f64; N]);

impl<const N: usize> FixedInputs<'_, N> {
    /// The value of input `port`, in its bus unit.
    #[inline(always)]
    pub fn get<Q>(&self, port: In<Q>) -> f64 {
        self.0[port.0]
    }

    /// Input `port` read as a flag (`> 0.5`).
    #[inline(always)]
    pub fn flag<Q>(&self, port: In<Q>) -> bool {
        self.0[port.0] > 0.5
    }
}

/// Write view of a component's outputs for one evaluation.
pub struct Outputs<'a>(pub &'a mut [f64]);

impl<'a> Outputs<'a> {
    /// Sets output `port`, in its bus unit.
    #[inline(always)]
    pub fn set<Q>(&mut self, port: Out<Q>, value: f64) {
        self.0[port.0] = value;
    }
    /// Sets output number `index` (for components with dynamic port lists).
    #[inline(always)]
    pub fn set_at(&mut self, index: usize, value: f64) {
        self.0[index] = value;
    }

    /// The first `N` outputs as a fixed-size view (`N` = the component's `output::COUNT`):
    /// one length check here, none for the writes by port handle. Panics when there are fewer
    /// than `N` outputs, which the assembly never hands a component.
    #[inline(always)]
    pub fn fixed<const N: usize>(self) -> FixedOutputs<'a, N> {
        let len = self.0.len();
        match self.0.first_chunk_mut::<N>() {
            Some(a) => FixedOutputs(a),
            None => panic!("{len} outputs given, {N} declared"),
        }
    }
}

/// [`Outputs`] as an array of the component's `N` ports (see [`Outputs::fixed`]).
pub struct FixedOutputs<'a, const N: usize>(pub &'a mut [f64; N]);

impl<const N: usize> FixedOutputs<'_, N> {
    /// Sets output `port`, in its bus unit.
    #[inline(always)]
    pub fn set<Q>(&mut self, port: Out<Q>, value: f64) {
        self.0[port.0] = value;
    }
}

/// The outputs of a step as an array of the component's `N` ports, for
/// [`Component::update_with_outputs`](crate::Component::update_with_outputs). Panics when
/// there are fewer than `N`, which the assembly never hands a component.
#[inline(always)]
pub fn fixed_outputs<const N: usize>(y: &[f64]) -> &[f64; N] {
    match y.first_chunk::<N>() {
        Some(a) => a,
        None => panic!("{} outputs given, {N} declared", y.len()),
    }
}

#[doc(hidden)]
#[macro_export]
macro_rules! __port_flag {
    () => {
        false
    };
    (optional) => {
        true
    };
}

/// Declares a component's ports once and generates, in the calling module:
///
/// - `mod input` and `mod output` with one typed handle constant per port
///   (`input::torque_cmd: In<q::Torque>`),
/// - `fn input_ports() -> Vec<InputPort>` and `fn output_ports() -> Vec<OutputPort>`.
///
/// ```
/// mod motor {
///     plant_core::ports! {
///         inputs {
///             /// Torque command, Nm, positive motoring.
///             torque_cmd: Torque = 0.0;
///             /// Shaft speed, rad/s.
///             speed: AngularVelocity = 0.0;
///             /// Extra load, W (may stay unconnected).
///             extra: Power = 0.0, optional;
///         }
///         outputs {
///             /// Delivered torque, Nm.
///             torque: Torque = 0.0 => [torque_cmd, speed];
///             /// Winding temperature, K (state only).
///             temp: Temperature = 298.15 => [];
///         }
///     }
/// }
/// assert_eq!(motor::input::speed.index(), 1);
/// assert_eq!(motor::output_ports()[0].feedthrough, vec![0, 1]);
/// assert!(motor::input_ports()[2].optional);
/// ```
#[macro_export]
macro_rules! ports {
    (
        inputs {
            $( $(#[doc = $idoc:literal])* $iname:ident : $iq:ident = $istart:expr $(, $iflag:ident)? ; )*
        }
        outputs {
            $( $(#[doc = $odoc:literal])* $oname:ident : $oq:ident = $ostart:expr => [ $($ft:ident),* $(,)? ] ; )*
        }
    ) => {
        #[allow(non_camel_case_types, dead_code, clippy::enum_variant_names)]
        #[derive(Clone, Copy)]
        #[repr(usize)]
        enum __InIdx { $($iname,)* __End }
        #[allow(non_camel_case_types, dead_code, clippy::enum_variant_names)]
        #[derive(Clone, Copy)]
        #[repr(usize)]
        enum __OutIdx { $($oname,)* __End }

        /// Typed handles of the input ports.
        #[allow(non_upper_case_globals, dead_code)]
        pub mod input {
            $( $(#[doc = $idoc])* pub const $iname: $crate::In<$crate::q::$iq> = $crate::In::new(super::__InIdx::$iname as usize); )*
            /// Number of inputs.
            pub const COUNT: usize = super::__InIdx::__End as usize;
        }
        /// Typed handles of the output ports.
        #[allow(non_upper_case_globals, dead_code)]
        pub mod output {
            $( $(#[doc = $odoc])* pub const $oname: $crate::Out<$crate::q::$oq> = $crate::Out::new(super::__OutIdx::$oname as usize); )*
            /// Number of outputs.
            pub const COUNT: usize = super::__OutIdx::__End as usize;
        }

        /// Declarations of the input ports, in handle order.
        #[allow(dead_code)]
        pub fn input_ports() -> ::std::vec::Vec<$crate::InputPort> {
            ::std::vec![$(
                $crate::InputPort {
                    name: ::std::borrow::Cow::Borrowed(stringify!($iname)),
                    quantity: $crate::Quantity::$iq,
                    start: $istart,
                    optional: $crate::__port_flag!($($iflag)?),
                    doc: ::std::borrow::Cow::Borrowed(concat!($($idoc,)* "")),
                },
            )*]
        }

        /// Declarations of the output ports, in handle order.
        #[allow(dead_code)]
        pub fn output_ports() -> ::std::vec::Vec<$crate::OutputPort> {
            ::std::vec![$(
                $crate::OutputPort {
                    name: ::std::borrow::Cow::Borrowed(stringify!($oname)),
                    quantity: $crate::Quantity::$oq,
                    start: $ostart,
                    feedthrough: ::std::vec![$(__InIdx::$ft as usize),*],
                    doc: ::std::borrow::Cow::Borrowed(concat!($($odoc,)* "")),
                },
            )*]
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn fixed_views_read_and_write_like_the_slices(v in prop::collection::vec(-1e6f64..1e6, 4..12)) {
            let u = Inputs::new(&v);
            let f = u.fixed::<4>();
            for i in 0..4 {
                let h: In<crate::q::Power> = In::new(i);
                prop_assert_eq!(f.get(h).to_bits(), u.get(h).to_bits());
                prop_assert_eq!(f.flag(h), u.flag(h));
            }
            let mut a = v.clone();
            let mut b = v.clone();
            let mut fy = Outputs(&mut a).fixed::<4>();
            let mut sy = Outputs(&mut b);
            for i in 0..4 {
                let h: Out<crate::q::Power> = Out::new(i);
                fy.set(h, i as f64);
                sy.set(h, i as f64);
            }
            prop_assert_eq!(&a, &b);
            prop_assert_eq!(fixed_outputs::<4>(&a), &b[..4]);
        }
    }

    #[test]
    #[should_panic(expected = "2 inputs given, 3 declared")]
    fn a_short_input_slice_is_named() {
        let _ = Inputs::new(&[1.0, 2.0]).fixed::<3>();
    }
}
