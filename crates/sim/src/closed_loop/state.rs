//! The loop's state `x = (ξ, v, z)`: its dimension and nalgebra's storage for it.

use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, DimMul, DimProd, OVector, U3};
use spacemanip_model::PlantStorage;

/// The dimension of the closed loop's state: three blocks of `nv` (configuration or chart
/// coordinates, velocity, controller state).
pub type StateDim<Nv> = DimProd<Nv, U3>;

/// The loop's state `(ξ, v, z)`.
pub type LoopState<Nv> = OVector<f64, StateDim<Nv>>;

/// nalgebra's storage for a closed loop over a plant of dimensions `(Nq, Nv, Nu)`: the
/// plant's and the state's (`3 nv`, and its Jacobian).
pub trait LoopStorage<Nq: Dim, Nv: DimMul<U3>, Nu: Dim>:
    PlantStorage<Nq, Nv, Nu> + Allocator<StateDim<Nv>> + Allocator<StateDim<Nv>, StateDim<Nv>>
{
}

impl<Nq: Dim, Nv: DimMul<U3>, Nu: Dim> LoopStorage<Nq, Nv, Nu> for DefaultAllocator where
    DefaultAllocator:
        PlantStorage<Nq, Nv, Nu> + Allocator<StateDim<Nv>> + Allocator<StateDim<Nv>, StateDim<Nv>>
{
}
