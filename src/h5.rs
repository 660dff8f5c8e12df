//! Typed HDF5 datasets for particle fields: scalars as `T[N]`, vectors as `f64[N,3]`.

use glam::DVec3;
use hdf5::{Group, H5Type};

/// A field type that has an HDF5 dataset layout.
pub trait H5Field: Sized + Copy {
    /// Dataset type name, for the schema and `inspect`.
    const TYPE: &'static str;
    /// Trailing dimension (1 for scalars, 3 for vectors).
    const WIDTH: usize;
    /// Write `data` as dataset `name` of `group`.
    fn write(group: &Group, name: &str, data: &[Self]) -> hdf5::Result<()>;
    /// Read dataset `name` of `group`.
    fn read(group: &Group, name: &str) -> hdf5::Result<Vec<Self>>;
}

fn write_1d<T: H5Type + Copy>(group: &Group, name: &str, data: &[T]) -> hdf5::Result<()> {
    let ds = group.new_dataset::<T>().shape(data.len()).create(name)?;
    if !data.is_empty() {
        ds.write_raw(data)?;
    }
    Ok(())
}

fn read_1d<T: H5Type + Copy>(group: &Group, name: &str) -> hdf5::Result<Vec<T>> {
    let ds = group.dataset(name)?;
    if ds.ndim() != 1 {
        return Err(format!("{name}: expected a 1-D dataset, found shape {:?}", ds.shape()).into());
    }
    if ds.size() == 0 {
        return Ok(Vec::new());
    }
    ds.read_raw::<T>()
}

macro_rules! scalar_field {
    ($t:ty, $name:literal) => {
        impl H5Field for $t {
            const TYPE: &'static str = $name;
            const WIDTH: usize = 1;
            fn write(group: &Group, name: &str, data: &[Self]) -> hdf5::Result<()> {
                write_1d(group, name, data)
            }
            fn read(group: &Group, name: &str) -> hdf5::Result<Vec<Self>> {
                read_1d(group, name)
            }
        }
    };
}

scalar_field!(u64, "u64");
scalar_field!(u32, "u32");
scalar_field!(u8, "u8");
scalar_field!(f64, "f64");

impl H5Field for DVec3 {
    const TYPE: &'static str = "f64";
    const WIDTH: usize = 3;
    fn write(group: &Group, name: &str, data: &[Self]) -> hdf5::Result<()> {
        write_vec3(group, name, data)
    }
    fn read(group: &Group, name: &str) -> hdf5::Result<Vec<Self>> {
        read_vec3(group, name)
    }
}

/// Write `&[DVec3]` as an `f64[N,3]` dataset.
pub fn write_vec3(group: &Group, name: &str, data: &[DVec3]) -> hdf5::Result<()> {
    let flat: &[f64] = bytemuck::cast_slice(data);
    let ds = group.new_dataset::<f64>().shape((data.len(), 3)).create(name)?;
    if !data.is_empty() {
        ds.write_raw(flat)?;
    }
    Ok(())
}

/// Read an `f64[N,3]` dataset.
pub fn read_vec3(group: &Group, name: &str) -> hdf5::Result<Vec<DVec3>> {
    let ds = group.dataset(name)?;
    let shape = ds.shape();
    if shape.len() != 2 || shape[1] != 3 {
        return Err(format!("{name}: expected shape (N, 3), found {shape:?}").into());
    }
    if shape[0] == 0 {
        return Ok(Vec::new());
    }
    let flat = ds.read_raw::<f64>()?;
    Ok(flat.chunks_exact(3).map(|c| DVec3::new(c[0], c[1], c[2])).collect())
}

/// Write a scalar attribute.
pub fn attr<T: H5Type>(loc: &hdf5::Location, name: &str, value: T) -> hdf5::Result<()> {
    loc.new_attr::<T>().create(name)?.write_scalar(&value)
}

/// Write a string attribute (variable-length UTF-8).
pub fn attr_str(loc: &hdf5::Location, name: &str, value: &str) -> hdf5::Result<()> {
    let v: hdf5::types::VarLenUnicode =
        value.parse().map_err(|e| hdf5::Error::from(format!("attribute {name}: {e}")))?;
    loc.new_attr::<hdf5::types::VarLenUnicode>().create(name)?.write_scalar(&v)
}

/// Read a scalar attribute.
pub fn read_attr<T: H5Type>(loc: &hdf5::Location, name: &str) -> hdf5::Result<T> {
    loc.attr(name)?.read_scalar::<T>()
}

/// Read a string attribute.
pub fn read_attr_str(loc: &hdf5::Location, name: &str) -> hdf5::Result<String> {
    let v: hdf5::types::VarLenUnicode = loc.attr(name)?.read_scalar()?;
    Ok(v.as_str().to_string())
}
