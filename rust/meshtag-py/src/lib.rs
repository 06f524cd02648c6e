//! `meshtag._native`: the Python binding of the `meshtag` core.
//!
//! Thin on purpose: read the numpy arrays (borrowing their memory when the dtype and layout
//! allow), call the core with the GIL released and panics caught, and hand the results back as
//! numpy arrays. No algorithm lives here. The public package `meshtag` re-exports this module.

use std::any::Any;
use std::fmt::Display;
use std::panic::{self, AssertUnwindSafe};
use std::sync::Arc;

use glam::DVec3;
use numpy::ndarray::{Array1, Array2, Array3, ArrayViewD};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArrayDescrMethods, PyArrayDyn, PyArrayMethods,
    PyReadonlyArrayDyn, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::create_exception;
use pyo3::exceptions::{PyIndexError, PyOverflowError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PySlice, PyTuple};
use rayon::prelude::*;

use meshtag::{ChartKind, Mode, Shape, Step, TagOptions};

mod synth;

create_exception!(
    meshtag,
    MeshError,
    PyValueError,
    "A mesh or a tag request was rejected; the message names the problem."
);

// ---------------------------------------------------------------------------------------------
// Errors: everything that can go wrong at the boundary becomes a Python exception here, once.

/// What a call into the binding can fail with.
#[derive(Debug)]
enum Error {
    /// The core rejected the input: `meshtag.MeshError` with the core's message.
    Mesh(meshtag::MeshError),
    /// The binding rejected an array (shape, dtype, index range): `meshtag.MeshError` too.
    Input(String),
    /// A panic inside Rust (a bug): `RuntimeError`, never an abort.
    Panic(String),
    /// `Tag.check` found a broken promise (a bug in the core): `RuntimeError`.
    Invariant(String),
    /// An error raised by Python itself while reading the arguments.
    Py(PyErr),
}

impl From<meshtag::MeshError> for Error {
    fn from(e: meshtag::MeshError) -> Self {
        Error::Mesh(e)
    }
}

impl From<PyErr> for Error {
    fn from(e: PyErr) -> Self {
        Error::Py(e)
    }
}

impl From<Error> for PyErr {
    fn from(e: Error) -> PyErr {
        match e {
            Error::Mesh(e) => MeshError::new_err(e.to_string()),
            Error::Input(message) => MeshError::new_err(message),
            Error::Panic(message) => PyRuntimeError::new_err(format!("internal error in meshtag: {message}")),
            Error::Invariant(message) => {
                PyRuntimeError::new_err(format!("meshtag invariant broken: {message}"))
            }
            Error::Py(e) => e,
        }
    }
}

/// Runs core work with the GIL released, turning a panic into [`Error::Panic`].
fn run_core<T, F>(py: Python<'_>, work: F) -> Result<T, Error>
where
    T: Send,
    F: FnOnce() -> Result<T, Error> + Send,
{
    py.detach(|| {
        panic::catch_unwind(AssertUnwindSafe(work))
            .unwrap_or_else(|payload| Err(Error::Panic(panic_message(payload.as_ref()))))
    })
}

fn panic_message(payload: &(dyn Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic with a non-text payload".to_owned()
    }
}

// ---------------------------------------------------------------------------------------------
// Reading arrays. Shapes and dtypes are checked with the GIL held; the element conversion runs
// inside `run_core`, on views of the numpy memory (no copy when dtype and C layout match).

/// `obj` as a numpy array: itself if it is one, else `numpy.asarray(obj)`; what numpy cannot
/// turn into an array (a ragged list, say) is a `MeshError` naming the argument.
fn as_ndarray<'py>(name: &str, obj: &Bound<'py, PyAny>) -> Result<Bound<'py, PyUntypedArray>, Error> {
    if let Ok(array) = obj.cast::<PyUntypedArray>() {
        return Ok(array.clone());
    }
    let py = obj.py();
    let numpy = PyModule::import(py, "numpy")?;
    match numpy.call_method1("asarray", (obj,)) {
        Ok(array) => Ok(array.cast_into::<PyUntypedArray>().map_err(PyErr::from)?),
        Err(e) if e.is_instance_of::<PyValueError>(py) || e.is_instance_of::<PyTypeError>(py) => {
            Err(Error::Input(format!("{name} cannot be read as an array: {e}")))
        }
        Err(e) => Err(e.into()),
    }
}

/// `array.astype(dtype)`: a converted copy.
fn astype<'py>(array: &Bound<'py, PyUntypedArray>, dtype: &str) -> PyResult<Bound<'py, PyUntypedArray>> {
    Ok(array.call_method1("astype", (dtype,))?.cast_into::<PyUntypedArray>()?)
}

fn shape_text(shape: &[usize]) -> String {
    match shape {
        [n] => format!("({n},)"),
        _ => {
            let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
            format!("({})", dims.join(", "))
        }
    }
}

fn dtype_text(array: &Bound<'_, PyUntypedArray>) -> String {
    array.dtype().str().map(|s| s.to_string()).unwrap_or_else(|_| "?".to_owned())
}

/// Checks that `array` is 1-D, or 2-D with `columns` columns; `what` describes the shape.
fn check_shape(
    name: &str,
    array: &Bound<'_, PyUntypedArray>,
    columns: Option<usize>,
    what: &str,
) -> Result<(), Error> {
    let shape = array.shape();
    let ok = match columns {
        None => shape.len() == 1,
        Some(c) => shape.len() == 2 && shape[1] == c,
    };
    if ok {
        Ok(())
    } else {
        Err(Error::Input(format!("{name} must have shape {what}, got {}", shape_text(shape))))
    }
}

/// The dtype kind (`b'f'`, `b'i'`, `b'u'`, ...) of `array`.
fn kind(array: &Bound<'_, PyUntypedArray>) -> u8 {
    array.dtype().kind()
}

/// Positions as float32 or float64, borrowed from numpy.
enum Floats<'py> {
    F64(PyReadonlyArrayDyn<'py, f64>),
    F32(PyReadonlyArrayDyn<'py, f32>),
}

/// A view of [`Floats`] that may cross into `run_core`.
enum FloatView<'a> {
    F64(ArrayViewD<'a, f64>),
    F32(ArrayViewD<'a, f32>),
}

impl<'py> Floats<'py> {
    /// Reads an `(N, 3)` positions array of any floating dtype (float32 and float64 borrowed,
    /// others converted to float64).
    fn read(obj: &Bound<'py, PyAny>) -> Result<Self, Error> {
        let name = "positions";
        let mut array = as_ndarray(name, obj)?;
        check_shape(name, &array, Some(3), "(N, 3)")?;
        if kind(&array) != b'f' {
            return Err(Error::Input(format!(
                "{name} must have a floating-point dtype (float32 or float64), got {}",
                dtype_text(&array)
            )));
        }
        for attempt in 0..2 {
            if let Ok(a) = array.cast::<PyArrayDyn<f64>>() {
                return Ok(Floats::F64(a.try_readonly().map_err(PyErr::from)?));
            }
            if let Ok(a) = array.cast::<PyArrayDyn<f32>>() {
                return Ok(Floats::F32(a.try_readonly().map_err(PyErr::from)?));
            }
            if attempt == 0 {
                // Byte-swapped, float16, longdouble: one conversion to native float64.
                array = astype(&array, "float64")?;
            }
        }
        Err(Error::Input(format!("{name}: cannot read dtype {}", dtype_text(&array))))
    }

    fn view(&self) -> FloatView<'_> {
        match self {
            Floats::F64(a) => FloatView::F64(a.as_array()),
            Floats::F32(a) => FloatView::F32(a.as_array()),
        }
    }
}

impl FloatView<'_> {
    /// The positions for the core (which owns them): one pass over the numpy memory.
    fn to_points(&self) -> Vec<DVec3> {
        fn points<T: Copy + Into<f64> + Sync>(v: &ArrayViewD<'_, T>) -> Vec<DVec3> {
            match v.as_slice() {
                // C order: rows are consecutive triples, converted in parallel straight into
                // memory advised for 2 MB pages (a 1M-vertex mesh's 24 MB are otherwise ~6,000
                // page faults, which cost more than the copy).
                Some(s) => {
                    let mut out = meshtag::memory::vec_with_capacity(s.len() / 3);
                    out.par_extend(
                        s.par_chunks_exact(3).map(|c| DVec3::new(c[0].into(), c[1].into(), c[2].into())),
                    );
                    out
                }
                // Fortran order or strided: walk the rows (logical order, not memory order).
                None => {
                    v.rows().into_iter().map(|r| DVec3::new(r[0].into(), r[1].into(), r[2].into())).collect()
                }
            }
        }
        match self {
            FloatView::F64(v) => points(v),
            FloatView::F32(v) => points(v),
        }
    }
}

/// An integer element type numpy may hand us for an index array.
trait IndexElement: numpy::Element + Copy + Display + Into<i128> + Sync {
    fn to_u32(self) -> Option<u32>;
}

macro_rules! int_arrays {
    ($($variant:ident: $ty:ty),+ $(,)?) => {
        $(impl IndexElement for $ty {
            #[inline]
            fn to_u32(self) -> Option<u32> {
                u32::try_from(self).ok()
            }
        })+

        /// An index array of any integer dtype, borrowed from numpy.
        enum Ints<'py> { $($variant(PyReadonlyArrayDyn<'py, $ty>)),+ }

        /// A view of [`Ints`] that may cross into `run_core`.
        enum IntView<'a> { $($variant(ArrayViewD<'a, $ty>)),+ }

        impl<'py> Ints<'py> {
            fn cast(array: &Bound<'py, PyUntypedArray>) -> Option<Result<Self, Error>> {
                $(if let Ok(a) = array.cast::<PyArrayDyn<$ty>>() {
                    return Some(a.try_readonly().map(Ints::$variant).map_err(|e| PyErr::from(e).into()));
                })+
                None
            }

            fn view(&self) -> IntView<'_> {
                match self { $(Ints::$variant(a) => IntView::$variant(a.as_array())),+ }
            }
        }

        impl IntView<'_> {
            /// The indices as `u32`, checked: a negative value or one past `u32::MAX` is an
            /// error naming the array and the position.
            fn to_u32(&self, name: &str) -> Result<Vec<u32>, Error> {
                match self { $(IntView::$variant(v) => indices_u32(name, v)),+ }
            }
        }
    };
}

int_arrays!(U32: u32, I32: i32, I64: i64, U64: u64, U16: u16, I16: i16, U8: u8, I8: i8);

fn indices_u32<T: IndexElement>(name: &str, v: &ArrayViewD<'_, T>) -> Result<Vec<u32>, Error> {
    let convert = |i: usize, x: T| {
        x.to_u32().ok_or_else(|| {
            let position = match v.shape() {
                [_, c] => format!("{}, {}", i / c, i % c),
                _ => i.to_string(),
            };
            let why = if x.into() < 0 {
                "indices must be >= 0".to_owned()
            } else {
                format!("indices must fit in 32 bits (at most {})", u32::MAX)
            };
            Error::Input(format!("{name}[{position}] is {x}: {why}"))
        })
    };
    match v.as_slice() {
        // Contiguous and all in range (checked first, in parallel): converted in parallel into
        // memory advised for 2 MB pages. Otherwise one pass that stops at the first bad index.
        Some(s) if s.par_iter().all(|&x| x.to_u32().is_some()) => {
            let mut out = meshtag::memory::vec_with_capacity(s.len());
            out.par_extend(s.par_iter().map(|&x| x.to_u32().unwrap_or(u32::MAX)));
            Ok(out)
        }
        Some(s) => s.iter().enumerate().map(|(i, &x)| convert(i, x)).collect(),
        None => v.iter().enumerate().map(|(i, &x)| convert(i, x)).collect(),
    }
}

impl<'py> Ints<'py> {
    /// Reads an index array of any integer dtype; `columns` and `what` give its shape.
    fn read(name: &str, obj: &Bound<'py, PyAny>, columns: Option<usize>, what: &str) -> Result<Self, Error> {
        let mut array = as_ndarray(name, obj)?;
        check_shape(name, &array, columns, what)?;
        let k = kind(&array);
        if k != b'i' && k != b'u' {
            return Err(Error::Input(format!(
                "{name} must have an integer dtype, got {}",
                dtype_text(&array)
            )));
        }
        if let Some(ints) = Ints::cast(&array) {
            return ints;
        }
        // A byte-swapped or otherwise unusual integer dtype: one conversion to a native one.
        let target = if k == b'i' { "int64" } else { "uint64" };
        array = astype(&array, target)?;
        Ints::cast(&array)
            .unwrap_or_else(|| Err(Error::Input(format!("{name}: cannot read dtype {}", dtype_text(&array)))))
    }
}

// ---------------------------------------------------------------------------------------------
// Topology

/// The smallest side the bounding box of a mesh may have (its largest side), the counterpart
/// of `meshtag::MAX_COORDINATE`. A float64 mesh much smaller tags wrong without an error
/// (lengths to the fourth power underflow: a grid scaled by 1e-80 tags other faces than at 1,
/// by 1e-170 it reaches one level instead of four), and below float32's smallest normal
/// number (1.2e-38) the float32 outputs (`anchor_points`, `vertex_uv` through the chart) lose
/// their digits; above 1e-30 float32's rounding near the origin stays below 1e-15 of the mesh.
const MIN_EXTENT: f64 = 1e-30;

/// `topo`, or a `MeshError` if it spans less than [`MIN_EXTENT`].
fn spans_enough(topo: meshtag::Topology) -> Result<meshtag::Topology, Error> {
    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    for v in 0..topo.num_vertices() as u32 {
        let p = topo.position(v);
        (lo, hi) = (lo.min(p), hi.max(p));
    }
    let extent = (hi - lo).max_element();
    if extent < MIN_EXTENT {
        return Err(Error::Input(format!(
            "the mesh spans only {extent:e} (the largest side of its bounding box): positions must \
             span at least {MIN_EXTENT:e} (scale the mesh up)"
        )));
    }
    Ok(topo)
}

/// A validated polygon mesh with its vertex -> face adjacency; immutable, shared across threads.
#[pyclass(frozen, module = "meshtag", name = "Topology")]
struct Topology {
    inner: Arc<meshtag::Topology>,
}

#[pymethods]
impl Topology {
    /// Builds the topology of a polygon mesh stored as Blender stores it. O(n), GIL released.
    #[new]
    fn new(
        py: Python<'_>,
        positions: &Bound<'_, PyAny>,
        face_offsets: &Bound<'_, PyAny>,
        face_vertices: &Bound<'_, PyAny>,
    ) -> Result<Self, Error> {
        let positions = Floats::read(positions)?;
        let offsets = Ints::read("face_offsets", face_offsets, None, "(F + 1,)")?;
        let corners = Ints::read("face_vertices", face_vertices, None, "(C,)")?;
        let (p, o, c) = (positions.view(), offsets.view(), corners.view());
        let inner = run_core(py, move || {
            let positions = p.to_points();
            let offsets = o.to_u32("face_offsets")?;
            let corners = c.to_u32("face_vertices")?;
            spans_enough(meshtag::Topology::new(positions, offsets, corners)?)
        })?;
        Ok(Topology { inner: Arc::new(inner) })
    }

    /// Builds the topology of a triangle mesh given as `(F, 3)` rows. O(n), GIL released.
    #[staticmethod]
    fn from_triangles(
        py: Python<'_>,
        positions: &Bound<'_, PyAny>,
        triangles: &Bound<'_, PyAny>,
    ) -> Result<Self, Error> {
        let positions = Floats::read(positions)?;
        let triangles = Ints::read("triangles", triangles, Some(3), "(F, 3)")?;
        let (p, t) = (positions.view(), triangles.view());
        let inner = run_core(py, move || {
            let positions = p.to_points();
            // uint32 in C order is borrowed and copied once by the core; anything else is
            // converted once, and the core keeps the conversion.
            match &t {
                IntView::U32(v) if v.as_slice().is_some() => {
                    let (rows, rest) = v.as_slice().expect("checked").as_chunks::<3>();
                    debug_assert!(rest.is_empty(), "the shape check guarantees 3 columns");
                    spans_enough(meshtag::Topology::from_triangles(positions, rows)?)
                }
                _ => {
                    spans_enough(meshtag::Topology::from_triangle_corners(positions, t.to_u32("triangles")?)?)
                }
            }
        })?;
        Ok(Topology { inner: Arc::new(inner) })
    }

    /// Number of faces.
    #[getter]
    fn num_faces(&self) -> usize {
        self.inner.num_faces()
    }

    /// Number of vertices.
    #[getter]
    fn num_vertices(&self) -> usize {
        self.inner.num_vertices()
    }

    /// Tags the faces around `face` up to `levels` levels. O(size of the region), GIL released.
    ///
    /// Every argument is read here, with the GIL held: a value of the wrong type (a float or a
    /// bool for `face`, an integer past 64 bits, a number for `mode`) is a `MeshError` naming
    /// it, as a value out of range is. `None` for an option means its default.
    #[pyo3(
        signature = (face, levels, mode=None, chart=None, shape=None, aspect=None, angle=None, step=None),
        text_signature = "(self, face, levels, mode=\"robust\", chart=\"exp\", shape=\"square\", aspect=1.0, angle=0.0, step=None)"
    )]
    #[allow(clippy::too_many_arguments)]
    fn tag(
        &self,
        py: Python<'_>,
        face: &Bound<'_, PyAny>,
        levels: &Bound<'_, PyAny>,
        mode: Option<&Bound<'_, PyAny>>,
        chart: Option<&Bound<'_, PyAny>>,
        shape: Option<&Bound<'_, PyAny>>,
        aspect: Option<&Bound<'_, PyAny>>,
        angle: Option<&Bound<'_, PyAny>>,
        step: Option<&Bound<'_, PyAny>>,
    ) -> Result<Tag, Error> {
        let num_faces = self.inner.num_faces() as u32;
        let face = match integer_arg("face", face)? {
            Ok(f) => {
                u32::try_from(f).map_err(|_| meshtag::MeshError::SeedOutOfRange { face: f, num_faces })?
            }
            Err(text) => return Err(Error::Input(meshtag::seed_out_of_range(&text, num_faces))),
        };
        let levels_expected = "an integer >= 0 that fits in 32 bits";
        let levels = match integer_arg("levels", levels)? {
            Ok(l) => u32::try_from(l).map_err(|_| meshtag::MeshError::InvalidOption {
                name: "levels",
                value: l.to_string(),
                expected: levels_expected,
            })?,
            Err(value) => {
                return Err(meshtag::MeshError::InvalidOption {
                    name: "levels",
                    value,
                    expected: levels_expected,
                }
                .into());
            }
        };
        let options = TagOptions {
            mode: text_arg("mode", mode, "robust")?.parse::<Mode>()?,
            chart: text_arg("chart", chart, "exp")?.parse::<ChartKind>()?,
            shape: text_arg("shape", shape, "square")?.parse::<Shape>()?,
            aspect: number_arg("aspect", aspect, 1.0)?,
            angle: number_arg("angle", angle, 0.0)?,
            step: parse_step(step)?,
        };
        options.validate()?;
        let topo = Arc::clone(&self.inner);
        let native = run_core(py, move || {
            let tagging = topo.tag(face, levels, &options)?;
            NativeTag::new(tagging, topo)
        })?;
        Ok(native.into_python(py)?)
    }

    fn __repr__(&self) -> String {
        format!(
            "meshtag.Topology(num_vertices={}, num_faces={})",
            self.inner.num_vertices(),
            self.inner.num_faces()
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Reading scalar arguments: a wrong type is a `MeshError` naming the argument, like a bad value.

/// `type(obj).__name__` and `repr(obj)`, for messages.
fn describe(obj: &Bound<'_, PyAny>) -> String {
    let name = obj.get_type().name().map_or_else(|_| "?".to_owned(), |n| n.to_string());
    let repr = obj.repr().map_or_else(|_| "?".to_owned(), |r| r.to_string());
    format!("{name} {repr}")
}

/// A Python `bool` or a `numpy.bool_`: refused where a number is wanted (`True` is not face 1).
fn is_bool(obj: &Bound<'_, PyAny>) -> bool {
    let ty = obj.get_type();
    obj.is_instance_of::<PyBool>()
        || (ty.name().is_ok_and(|n| n == "bool" || n == "bool_") && ty.module().is_ok_and(|m| m == "numpy"))
}

/// An integer argument (a Python `int` or anything with `__index__`, such as `numpy.int64`):
/// `Ok(Ok(value))`, or `Ok(Err(text))` for an integer beyond `i64` (the caller reports it as
/// out of range). A bool, a float or anything else is a `MeshError` naming `name`.
fn integer_arg(name: &str, obj: &Bound<'_, PyAny>) -> Result<Result<i64, String>, Error> {
    let py = obj.py();
    if is_bool(obj) {
        return Err(Error::Input(format!("{name} must be an integer, got {}", describe(obj))));
    }
    match obj.extract::<i64>() {
        Ok(v) => Ok(Ok(v)),
        Err(e) if e.is_instance_of::<PyOverflowError>(py) => Ok(Err(obj.str()?.to_string())),
        Err(e) if e.is_instance_of::<PyTypeError>(py) => {
            Err(Error::Input(format!("{name} must be an integer, got {}", describe(obj))))
        }
        Err(e) => Err(e.into()),
    }
}

/// A text option; `None` (or not given) is `default`. Anything but a `str` is a `MeshError`.
fn text_arg(name: &str, obj: Option<&Bound<'_, PyAny>>, default: &str) -> Result<String, Error> {
    match obj {
        None => Ok(default.to_owned()),
        Some(o) if o.is_none() => Ok(default.to_owned()),
        Some(o) => o
            .extract::<String>()
            .map_err(|_| Error::Input(format!("{name} must be a string, got {}", describe(o)))),
    }
}

/// A real-number option (an `int` or a `float`, numpy's too); `None` (or not given) is
/// `default`. A bool, a string or anything else is a `MeshError`, and so is an integer too
/// large for a float; the option's own range is checked by `TagOptions::validate`.
fn number_arg(name: &str, obj: Option<&Bound<'_, PyAny>>, default: f64) -> Result<f64, Error> {
    let Some(o) = obj.filter(|o| !o.is_none()) else { return Ok(default) };
    let py = o.py();
    if is_bool(o) {
        return Err(Error::Input(format!("{name} must be a number, got {}", describe(o))));
    }
    match o.extract::<f64>() {
        Ok(v) => Ok(v),
        Err(e) if e.is_instance_of::<PyOverflowError>(py) => {
            Err(Error::Input(format!("{name} {} is too large: expected a finite number", o.str()?)))
        }
        Err(e) if e.is_instance_of::<PyTypeError>(py) || e.is_instance_of::<PyValueError>(py) => {
            Err(Error::Input(format!("{name} must be a number, got {}", describe(o))))
        }
        Err(e) => Err(e.into()),
    }
}

/// `step`: `None` (the default, "seed"), `"seed"`, `"local"`, or a length in model units.
fn parse_step(step: Option<&Bound<'_, PyAny>>) -> Result<Step, Error> {
    let Some(step) = step.filter(|s| !s.is_none()) else { return Ok(Step::default()) };
    if let Ok(text) = step.extract::<String>() {
        return Ok(text.parse::<Step>()?);
    }
    let invalid = || meshtag::MeshError::InvalidOption {
        name: "step",
        value: step.repr().map_or_else(|_| "?".into(), |r| r.to_string()),
        expected: "\"seed\", \"local\" or a finite length > 0",
    };
    if is_bool(step) {
        return Err(invalid().into());
    }
    match step.extract::<f64>() {
        Ok(len) => Ok(Step::Length(len)),
        Err(e)
            if e.is_instance_of::<PyOverflowError>(step.py())
                || e.is_instance_of::<PyTypeError>(step.py()) =>
        {
            Err(invalid().into())
        }
        Err(e) if e.is_instance_of::<PyValueError>(step.py()) => Err(invalid().into()),
        Err(e) => Err(e.into()),
    }
}

// ---------------------------------------------------------------------------------------------
// Tag

/// A tag's arrays, shaped for numpy but still free of Python (built with the GIL released).
struct NativeTag {
    core: Arc<meshtag::Tagging>,
    topology: Arc<meshtag::Topology>,
    anchor_vertices: Array2<i64>,
    anchor_points: Array3<f32>,
    anchor_chart: Array3<f64>,
    vertex_uv: Array2<f32>,
    vertex_chart: Array2<f64>,
}

impl NativeTag {
    /// Shapes the core's result; a value that float32 (or float64) cannot hold is a
    /// `MeshError` naming the array, never a silent infinity or NaN in the output.
    fn new(t: meshtag::Tagging, topology: Arc<meshtag::Topology>) -> Result<Self, Error> {
        check_outputs(&t)?;
        let boxes = t.anchors.len();
        let m = t.vertices.len();
        let anchors = t.anchors.iter().flatten();
        let anchor_vertices: Vec<i64> = anchors.clone().map(|a| a.vertex.map_or(-1, i64::from)).collect();
        let anchor_points: Vec<f32> = anchors.clone().flat_map(|a| a.point.as_vec3().to_array()).collect();
        let anchor_chart: Vec<f64> = anchors.flat_map(|a| a.chart.to_array()).collect();
        let vertex_uv: Vec<f32> = t.vertex_uv.iter().flatten().copied().collect();
        let vertex_chart: Vec<f64> = t.vertex_chart.iter().flat_map(|c| c.to_array()).collect();
        let shaped = "the core's per-box and per-vertex arrays have matching lengths";
        Ok(NativeTag {
            anchor_vertices: Array2::from_shape_vec((boxes, 4), anchor_vertices).expect(shaped),
            anchor_points: Array3::from_shape_vec((boxes, 4, 3), anchor_points).expect(shaped),
            anchor_chart: Array3::from_shape_vec((boxes, 4, 2), anchor_chart).expect(shaped),
            vertex_uv: Array2::from_shape_vec((m, 2), vertex_uv).expect(shaped),
            vertex_chart: Array2::from_shape_vec((m, 2), vertex_chart).expect(shaped),
            core: Arc::new(t),
            topology,
        })
    }

    /// Hands the buffers to numpy: the reshaped ones move, the core's flat ones are copied
    /// (O(region); the core result is kept for `Tag.check`). Every array is read-only: they
    /// are the tag's result, shared by everyone who reads the attribute (and `level(l)` views
    /// `faces`), so writing into one would change the tag for all of them.
    fn into_python(self, py: Python<'_>) -> PyResult<Tag> {
        let t = &self.core;
        Ok(Tag {
            faces: read_only(PyArray1::from_slice(py, &t.faces))?,
            level_offsets: read_only(PyArray1::from_slice(py, &t.level_offsets))?,
            anchor_vertices: read_only(self.anchor_vertices.into_pyarray(py))?,
            anchor_points: read_only(self.anchor_points.into_pyarray(py))?,
            anchor_chart: read_only(self.anchor_chart.into_pyarray(py))?,
            vertices: read_only(PyArray1::from_slice(py, &t.vertices))?,
            vertex_levels: read_only(PyArray1::from_slice(py, &t.vertex_levels))?,
            vertex_uv: read_only(self.vertex_uv.into_pyarray(py))?,
            vertex_chart: read_only(self.vertex_chart.into_pyarray(py))?,
            seed_center: read_only(PyArray1::from_slice(py, &t.seed_center.to_array()))?,
            seed_normal: read_only(PyArray1::from_slice(py, &t.seed_normal.to_array()))?,
            core: self.core,
            topology: self.topology,
        })
    }
}

/// `array.setflags(write=False)`, then a view of it for keeping: numpy lets the owner of its
/// data be made writeable again (`setflags(write=True)`), but not a view of a read-only array.
fn read_only<T: numpy::Element, D: numpy::ndarray::Dimension>(
    array: Bound<'_, numpy::PyArray<T, D>>,
) -> PyResult<Py<numpy::PyArray<T, D>>> {
    let kwargs = PyDict::new(array.py());
    kwargs.set_item("write", false)?;
    array.call_method("setflags", (), Some(&kwargs))?;
    let view = array.call_method0("view")?.cast_into::<numpy::PyArray<T, D>>()?;
    Ok(view.unbind())
}

/// The float outputs are finite and the float32 ones fit float32: positions within
/// `meshtag::MAX_COORDINATE` keep the core's arithmetic finite, but an anchor point past
/// 3.4e38 (a float64 mesh that large) has no float32 value, and a result that is not finite
/// anyway (a mesh so small its lengths underflow) must not reach the caller as NaN.
fn check_outputs(t: &meshtag::Tagging) -> Result<(), Error> {
    let f32_max = f64::from(f32::MAX);
    for (l, corners) in t.anchors.iter().enumerate() {
        for (k, a) in corners.iter().enumerate() {
            if !a.point.is_finite() || a.point.abs().max_element() > f32_max {
                return Err(Error::Input(format!(
                    "anchor point {k} of level {l} is at {:e}, {:e}, {:e}: beyond float32's range \
                     (3.4e38), in which anchor_points are returned; scale the mesh down",
                    a.point.x, a.point.y, a.point.z
                )));
            }
            if !a.chart.is_finite() {
                return Err(non_finite("anchor_chart", l));
            }
        }
    }
    if let Some(i) = t.vertex_uv.iter().position(|uv| !(uv[0].is_finite() && uv[1].is_finite())) {
        return Err(non_finite("vertex_uv", i));
    }
    if let Some(i) = t.vertex_chart.iter().position(|c| !c.is_finite()) {
        return Err(non_finite("vertex_chart", i));
    }
    if !(t.seed_center.is_finite() && t.seed_normal.is_finite()) {
        return Err(Error::Input(
            "the seed face's centre or normal is not finite: the mesh's scale is outside what the \
             core computes in"
                .to_owned(),
        ));
    }
    Ok(())
}

fn non_finite(array: &str, row: usize) -> Error {
    Error::Input(format!(
        "{array}[{row}] is not finite: the mesh's scale (its edge lengths) is outside what the \
         core computes in"
    ))
}

/// The result of one tag: faces grouped by level, each level in counter-clockwise order.
#[pyclass(frozen, module = "meshtag", name = "Tag")]
struct Tag {
    /// uint32 (k,): tagged faces, level 0 first, each level in its order.
    #[pyo3(get)]
    faces: Py<PyArray1<u32>>,
    /// uint32 (levels_reached + 2,): level l is faces[level_offsets[l]:level_offsets[l + 1]].
    #[pyo3(get)]
    level_offsets: Py<PyArray1<u32>>,
    /// int64 (levels_reached + 1, 4): anchor vertex of each box corner, -1 if virtual.
    #[pyo3(get)]
    anchor_vertices: Py<PyArray2<i64>>,
    /// float32 (levels_reached + 1, 4, 3): anchor positions in space.
    #[pyo3(get)]
    anchor_points: Py<PyArray3<f32>>,
    /// float64 (levels_reached + 1, 4, 2): anchor positions in the chart.
    #[pyo3(get)]
    anchor_chart: Py<PyArray3<f64>>,
    /// uint32 (m,): vertices of tagged faces, increasing.
    #[pyo3(get)]
    vertices: Py<PyArray1<u32>>,
    /// uint32 (m,): lowest level of each vertex's tagged faces.
    #[pyo3(get)]
    vertex_levels: Py<PyArray1<u32>>,
    /// float32 (m, 2): chart coordinates with B^levels_reached mapped onto the unit square.
    #[pyo3(get)]
    vertex_uv: Py<PyArray2<f32>>,
    /// float64 (m, 2): chart coordinates (seed centre at the origin).
    #[pyo3(get)]
    vertex_chart: Py<PyArray2<f64>>,
    /// float64 (3,): centre of the seed quad.
    #[pyo3(get)]
    seed_center: Py<PyArray1<f64>>,
    /// float64 (3,): unit normal of the seed quad.
    #[pyo3(get)]
    seed_normal: Py<PyArray1<f64>>,
    core: Arc<meshtag::Tagging>,
    topology: Arc<meshtag::Topology>,
}

#[pymethods]
impl Tag {
    /// The seed face.
    #[getter]
    fn seed_face(&self) -> u32 {
        self.core.seed_face
    }

    /// The number of levels asked for.
    #[getter]
    fn levels_requested(&self) -> u32 {
        self.core.levels_requested
    }

    /// The highest level that holds faces.
    #[getter]
    fn levels_reached(&self) -> u32 {
        self.core.levels_reached
    }

    /// A mesh border or the end of the connected component stopped growth.
    #[getter]
    fn hit_boundary(&self) -> bool {
        self.core.hit_boundary
    }

    /// uint32 (k,): the level of each entry of `faces`.
    fn face_levels<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<u32>> {
        Array1::from_iter(self.core.face_levels().map(|(_, l)| l)).into_pyarray(py)
    }

    /// Runs the core's invariant checker (disk, nesting, order of every region) on this tag;
    /// raises `RuntimeError` naming the broken promise. O(region), GIL released.
    fn check(&self, py: Python<'_>) -> Result<(), Error> {
        let (core, topology) = (Arc::clone(&self.core), Arc::clone(&self.topology));
        run_core(py, move || core.check(&topology).map_err(|e| Error::Invariant(e.to_string())))
    }

    /// `(fans, fan_sizes, faces, points)`, uint32 each, `fans`, `faces` and `points` sorted:
    /// everything this tag read from the mesh -- the vertices whose faces it listed (and how
    /// many faces each has), the faces whose vertex lists it read, the vertices whose positions
    /// it read. A mesh with the same counts that agrees on these gives the same tag.
    /// O(support), GIL released.
    fn support<'py>(&self, py: Python<'py>) -> Result<Bound<'py, PyTuple>, Error> {
        let (core, topology) = (Arc::clone(&self.core), Arc::clone(&self.topology));
        let s = run_core(py, move || Ok(core.support(&topology)))?;
        let arrays = [s.fans, s.fan_sizes, s.faces, s.points].map(|a| a.into_pyarray(py));
        Ok(PyTuple::new(py, arrays)?)
    }

    /// The faces of level `l` (a view into `faces`).
    fn level<'py>(&self, py: Python<'py>, l: i64) -> PyResult<Bound<'py, PyAny>> {
        let offsets = &self.core.level_offsets;
        let Some(i) = usize::try_from(l).ok().filter(|&i| i + 1 < offsets.len()) else {
            return Err(PyIndexError::new_err(format!(
                "level {l} out of range: levels 0..={} were reached",
                self.core.levels_reached
            )));
        };
        let (a, b) = (offsets[i] as isize, offsets[i + 1] as isize);
        self.faces.bind(py).get_item(PySlice::new(py, a, b, 1))
    }

    /// Work counters of the tag (they describe the work, not the result).
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = &self.core.stats;
        let d = PyDict::new(py);
        d.set_item("patch_faces", s.patch_faces)?;
        d.set_item("patch_vertices", s.patch_vertices)?;
        d.set_item("rings", s.rings)?;
        d.set_item("safety_net_faces", s.safety_net_faces)?;
        d.set_item("deferred", s.deferred)?;
        d.set_item("swallowed_component", s.swallowed_component)?;
        d.set_item("uv_conformal", s.uv.conformal)?;
        d.set_item("uv_square", s.uv.square)?;
        d.set_item("uv_flipped", s.uv.flipped)?;
        d.set_item("uv_moved", s.uv.moved)?;
        d.set_item("uv_global", s.uv.global)?;
        d.set_item("uv_circle", s.uv.circle)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let t = &self.core;
        format!(
            "meshtag.Tag(seed_face={}, levels_reached={}, faces={}, hit_boundary={})",
            t.seed_face,
            t.levels_reached,
            t.faces.len(),
            if t.hit_boundary { "True" } else { "False" }
        )
    }
}

// ---------------------------------------------------------------------------------------------
// Module

/// Panics inside Rust, through the same path as every core call: proves that a panic surfaces
/// as a Python exception. For the test suite only.
#[pyfunction]
fn _panic_for_test(py: Python<'_>) -> Result<(), Error> {
    run_core(py, || -> Result<(), Error> { panic!("deliberate panic from _panic_for_test") })
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("MeshError", m.py().get_type::<MeshError>())?;
    m.add_class::<Topology>()?;
    m.add_class::<Tag>()?;
    m.add_function(wrap_pyfunction!(_panic_for_test, m)?)?;
    synth::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
