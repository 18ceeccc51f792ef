//! Tensors: a shape, an element type and a pooled GPU buffer. Row-major and contiguous; reshape
//! is a view, every other change of layout is a copy kernel (see [`crate::ops::layout`]).

mod node;
mod shape;
mod storage;

use std::sync::Arc;

pub use crate::tensor_meta::DType;
pub use node::TensorId;
pub(crate) use node::{InputGrads, Node, Recorded, Saved, State};
pub use shape::Shape;
use storage::Storage;

use crate::{Error, Gpu, Result};

/// A shaped GPU buffer. Cloning shares the buffer; dropping the last clone returns it to the pool.
/// A tensor that tracks gradients also holds its place in the autograd graph.
#[derive(Clone)]
pub struct Tensor {
    shape: Shape,
    dtype: DType,
    storage: Arc<Storage>,
    node: Option<Arc<Node>>,
}

impl std::fmt::Debug for Tensor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Tensor({:?}, {})", self.dtype, self.shape)
    }
}

impl Tensor {
    /// An uninitialised tensor for a kernel to write.
    pub fn empty(gpu: &Gpu, shape: impl Into<Shape>, dtype: DType) -> Result<Self> {
        let shape = shape.into();
        let bytes = Self::checked_bytes(gpu, &shape, dtype)?;
        Ok(Self { storage: Arc::new(Storage::new(gpu, bytes)), shape, dtype, node: None })
    }

    /// Uploads f32 data; `data.len()` must equal the shape's element count.
    pub fn from_f32(gpu: &Gpu, data: &[f32], shape: impl Into<Shape>) -> Result<Self> {
        Self::upload(gpu, bytemuck::cast_slice(data), data.len(), shape.into(), DType::F32)
    }

    /// Uploads f32 data stored as the float type `dtype` (f16 rounds each value to nearest).
    pub fn from_f32_as(gpu: &Gpu, data: &[f32], shape: impl Into<Shape>, dtype: DType) -> Result<Self> {
        match dtype {
            DType::F32 => Self::from_f32(gpu, data, shape),
            DType::F16 => {
                let halves: Vec<u16> = data.iter().map(|&v| half::f16::from_f32(v).to_bits()).collect();
                Self::upload(gpu, bytemuck::cast_slice(&halves), data.len(), shape.into(), DType::F16)
            }
            DType::U32 => Err(Error::DType { op: "from_f32_as", expected: DType::F32, got: dtype }),
        }
    }

    /// Uploads u32 data (ids, indices).
    pub fn from_u32(gpu: &Gpu, data: &[u32], shape: impl Into<Shape>) -> Result<Self> {
        Self::upload(gpu, bytemuck::cast_slice(data), data.len(), shape.into(), DType::U32)
    }

    /// A tensor of zeros.
    pub fn zeros(gpu: &Gpu, shape: impl Into<Shape>, dtype: DType) -> Result<Self> {
        let tensor = Self::empty(gpu, shape, dtype)?;
        let buffer = tensor.buffer();
        gpu.record(|encoder| encoder.clear_buffer(buffer, 0, None));
        Ok(tensor)
    }

    fn upload(gpu: &Gpu, bytes: &[u8], len: usize, shape: Shape, dtype: DType) -> Result<Self> {
        if len != shape.numel() {
            return Err(Error::ShapeMismatch {
                op: "upload",
                lhs: Shape::new([len]),
                rhs: shape,
                why: "the data's length must equal the shape's element count".into(),
            });
        }
        Self::checked_bytes(gpu, &shape, dtype)?;
        Ok(Self { storage: Arc::new(Storage::with_data(gpu, bytes)?), shape, dtype, node: None })
    }

    fn checked_bytes(gpu: &Gpu, shape: &Shape, dtype: DType) -> Result<u64> {
        let bytes = (shape.numel() * dtype.size()) as u64;
        let limit = gpu.limits().max_storage_buffer_binding_size;
        if bytes > limit {
            return Err(Error::TooLarge { what: format!("a tensor of shape {shape}"), bytes, limit });
        }
        Ok(bytes)
    }

    /// Reads a float tensor back as f32 (runs all recorded work first; f16 widens exactly).
    pub fn to_vec_f32(&self) -> Result<Vec<f32>> {
        let bytes = self.read_bytes()?;
        match self.expect_float("to_vec_f32")? {
            DType::F16 => Ok(bytes.chunks_exact(2).map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32()).collect()),
            _ => Ok(bytemuck::cast_slice(&bytes).to_vec()),
        }
    }

    /// Reads the tensor back as u32.
    pub fn to_vec_u32(&self) -> Result<Vec<u32>> {
        self.expect_dtype("to_vec_u32", DType::U32)?;
        Ok(bytemuck::cast_slice(&self.read_bytes()?).to_vec())
    }

    /// Reads a one-element f32 tensor.
    pub fn to_scalar(&self) -> Result<f32> {
        if self.numel() != 1 {
            return Err(Error::InvalidArgument {
                op: "to_scalar",
                why: format!("the tensor has shape {}, not one element", self.shape),
            });
        }
        Ok(self.to_vec_f32()?[0])
    }

    fn read_bytes(&self) -> Result<Vec<u8>> {
        let bytes = (self.numel() * self.dtype.size()) as u64;
        self.storage.gpu().read_buffer(self.buffer(), bytes)
    }

    /// The same tensor as a new leaf of the autograd graph: ops on it record, and a backward
    /// pass through them leaves its gradient in the store.
    pub fn requires_grad(&self) -> Self {
        Self { node: Some(Node::leaf()), ..self.detach() }
    }

    /// The same data cut off from the autograd graph: no gradient flows through it.
    pub fn detach(&self) -> Self {
        Self { shape: self.shape.clone(), dtype: self.dtype, storage: self.storage.clone(), node: None }
    }

    /// Whether the tensor is part of an autograd graph (a leaf or an op's result).
    pub fn tracks_grad(&self) -> bool {
        self.node.is_some()
    }

    /// The identity the gradient store keys this tensor by, if it tracks gradients.
    pub fn id(&self) -> Option<TensorId> {
        self.node.as_ref().map(|n| n.id)
    }

    pub(crate) fn node(&self) -> Option<&Arc<Node>> {
        self.node.as_ref()
    }

    /// The same storage under `shape`, untracked: a view whose element count the caller checked.
    pub(crate) fn with_shape(self, shape: Shape) -> Self {
        Self { shape, ..self }
    }

    pub(crate) fn with_node(self, node: Arc<Node>) -> Self {
        Self { node: Some(node), ..self }
    }

    /// The tensor's float type (the precision float kernels run it at), or an error if it holds
    /// integers.
    pub fn expect_float(&self, op: &'static str) -> Result<DType> {
        if !self.dtype.is_float() {
            return Err(Error::DType { op, expected: DType::F32, got: self.dtype });
        }
        Ok(self.dtype)
    }

    /// Errors unless the tensor holds `dtype`.
    pub fn expect_dtype(&self, op: &'static str, dtype: DType) -> Result<()> {
        if self.dtype != dtype {
            return Err(Error::DType { op, expected: dtype, got: self.dtype });
        }
        Ok(())
    }

    /// The shape.
    pub fn shape(&self) -> &Shape {
        &self.shape
    }

    /// The dimensions.
    pub fn dims(&self) -> &[usize] {
        self.shape.dims()
    }

    /// Number of elements.
    pub fn numel(&self) -> usize {
        self.shape.numel()
    }

    /// Number of dimensions.
    pub fn rank(&self) -> usize {
        self.shape.rank()
    }

    /// The element type.
    pub fn dtype(&self) -> DType {
        self.dtype
    }

    /// The context the tensor lives on.
    pub fn gpu(&self) -> &Gpu {
        self.storage.gpu()
    }

    /// The buffer, for kernels. It may be larger than the tensor (pool size classes).
    pub fn buffer(&self) -> &wgpu::Buffer {
        self.storage.buffer()
    }

    /// Whether two tensors share one buffer.
    pub fn same_storage(&self, other: &Tensor) -> bool {
        Arc::ptr_eq(&self.storage, &other.storage)
    }
}
