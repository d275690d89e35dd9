//! One output field of the native batch as a numpy array that can be lent out: the vector env's
//! step hands the arrays the step wrote to Python as that step's results, without copying them,
//! and the next write of the field goes to a new array (ARCHITECTURE.md §6, "Outputs").
//!
//! A slot holds the field's current array and whether it is lent. Writers ask for a target: the
//! current array, or while it is lent a new uninitialized one of its shape, which becomes current
//! once the write has succeeded ([`Slot::install`]). Every writer of the batch writes every row of
//! every field a step can lend (`Batch::reset`, `reset_each` and `step` gather every env), so an
//! uninitialized target is written whole; `tests/batch.rs` checks that with marker-filled
//! buffers. A write that fails before writing (bad actions, an env that needs a reset) leaves
//! every array as it was. The one failure after the write, a SAME_STEP reset that cannot be
//! drawn (the step is applied and raises), leaves the lent fields at the last step's outputs and
//! the others at this one's until the next write; the step raised, so nothing reads them.

use numpy::{Element, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, PoisonError};

/// A field's current array and whether Python holds it as a step result.
pub(crate) struct Slot<T> {
    /// The current array (the mutex is held only to read or swap the handle, never across a
    /// call that releases the GIL).
    array: Mutex<Py<PyArrayDyn<T>>>,
    /// The current array was handed out as a step's result: it is the caller's now, and the next
    /// write goes to a new array.
    lent: AtomicBool,
    /// The field's shape (a new target has it, whatever the caller did to the lent array's).
    shape: Vec<usize>,
}

impl<T: Element + Copy> Slot<T> {
    /// A slot holding `array` (not lent).
    pub(crate) fn new(array: Bound<'_, PyArrayDyn<T>>) -> Self {
        Self {
            shape: array.shape().to_vec(),
            array: Mutex::new(array.unbind()),
            lent: AtomicBool::new(false),
        }
    }

    /// The current array.
    pub(crate) fn get<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<T>> {
        self.array
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .bind(py)
            .clone()
    }

    /// The array the next write goes to, and whether it is a new one: the current array, or
    /// while that is lent a new uninitialized array of the field's shape (which the writer must
    /// write whole and then [`Slot::install`]).
    pub(crate) fn target<'py>(&self, py: Python<'py>) -> (Bound<'py, PyArrayDyn<T>>, bool) {
        if !self.lent.load(Ordering::Acquire) {
            return (self.get(py), false);
        }
        // SAFETY: uninitialized memory of a plain numeric or bool type, which nothing reads
        // before it is written: the writer only writes it (through a `&mut` slice, whose
        // validity is that of the pointer, not of the bytes behind it) and writes every element
        // before `install` makes it readable, and a failed write drops it unread
        #[allow(unsafe_code)]
        let fresh = unsafe { PyArrayDyn::<T>::new(py, &self.shape[..], false) };
        (fresh, true)
    }

    /// Make `array`, written whole, the current array (not lent); the lent one stays the
    /// caller's.
    pub(crate) fn install(&self, array: Bound<'_, PyArrayDyn<T>>) {
        let old = std::mem::replace(
            &mut *self.array.lock().unwrap_or_else(PoisonError::into_inner),
            array.unbind(),
        );
        self.lent.store(false, Ordering::Release);
        // dropped with the mutex unlocked: the last reference's drop can run Python code (a
        // weakref callback), which may read this slot
        drop(old);
    }

    /// The current array as a step result: the array itself, now lent (the next write goes to a
    /// new one), or a copy when it is already lent, so that two results never share an array.
    pub(crate) fn lend<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<T>> {
        let current = self.get(py);
        if self.lent.swap(true, Ordering::AcqRel) {
            // SAFETY: the GIL is held, so no Python code writes the array while it is read
            #[allow(unsafe_code)]
            return unsafe { copied(py, &current) };
        }
        current
    }
}

/// A new numpy-owned copy of `src` (numpy allocates it: no Rust buffer and capsule behind it,
/// about half the cost of `to_owned_array().into_pyarray()` for the small arrays of a step's
/// infos).
///
/// SAFETY (callers): nothing writes `src` during the call: the batch writes its arrays only under
/// its lock, which the caller holds, and Python code cannot run while this holds the GIL.
#[allow(unsafe_code)]
pub(crate) unsafe fn copied<'py, T: Element + Copy>(
    py: Python<'py>,
    src: &Bound<'py, PyArrayDyn<T>>,
) -> Bound<'py, PyArrayDyn<T>> {
    // SAFETY: see above; the new array is written whole by the memcpy before anything can read it
    unsafe {
        let out = PyArrayDyn::<T>::new(py, src.shape(), false);
        match (src.as_slice(), out.as_slice_mut()) {
            (Ok(from), Ok(to)) => {
                to.copy_from_slice(from);
                out
            }
            _ => PyArrayDyn::from_array(py, &src.as_array()),
        }
    }
}

/// The getter of a `#[pyo3(get)]` slot field: the current array.
impl<'py, T: Element + Copy> IntoPyObject<'py> for &Slot<T> {
    type Target = PyArrayDyn<T>;
    type Output = Bound<'py, PyArrayDyn<T>>;
    type Error = std::convert::Infallible;

    fn into_pyobject(self, py: Python<'py>) -> Result<Self::Output, Self::Error> {
        Ok(self.get(py))
    }
}
