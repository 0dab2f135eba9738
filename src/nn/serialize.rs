//! Tensors to and from safetensors files, named as PyTorch's `state_dict` names them and
//! stored as PyTorch stores them (a Linear weight is `[out, in]`).
//!
//! Reading never half-succeeds: every tensor is checked (present, dtype, shape) before any
//! is used. Writing goes to a temporary file beside the target, then renames it, so a crash
//! leaves either the old file or the new one.

use std::collections::HashMap;
use std::fs;
use std::path::Path;

use safetensors::tensor::TensorView;
use safetensors::{Dtype as StDtype, SafeTensors};

#[derive(Debug, thiserror::Error)]
pub enum SerializeError {
    #[error("{file}: {source}")]
    Io {
        file: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{file}: not a valid safetensors file ({reason})")]
    Corrupt { file: String, reason: String },
    #[error("{file}: tensor '{tensor}' is missing")]
    Missing { file: String, tensor: String },
    #[error("{file}: tensor '{tensor}' has shape {found:?}, expected {expected:?}")]
    Shape {
        file: String,
        tensor: String,
        expected: Vec<usize>,
        found: Vec<usize>,
    },
    #[error("{file}: tensor '{tensor}' has dtype {found}, expected {expected}")]
    Dtype {
        file: String,
        tensor: String,
        expected: String,
        found: String,
    },
    #[error("{file}: {reason}")]
    Invalid { file: String, reason: String },
}

/// Element types stored in safetensors files.
pub trait Dtype: Copy {
    const DTYPE: StDtype;
    fn write_le(self, out: &mut Vec<u8>);
    fn read_le(bytes: &[u8]) -> Self;
}

impl Dtype for f32 {
    const DTYPE: StDtype = StDtype::F32;
    fn write_le(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn read_le(bytes: &[u8]) -> f32 {
        f32::from_le_bytes(bytes.try_into().expect("4 bytes"))
    }
}

impl Dtype for f64 {
    const DTYPE: StDtype = StDtype::F64;
    fn write_le(self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.to_le_bytes());
    }
    fn read_le(bytes: &[u8]) -> f64 {
        f64::from_le_bytes(bytes.try_into().expect("8 bytes"))
    }
}

/// One tensor ready to be written.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorData {
    pub name: String,
    pub shape: Vec<usize>,
    pub dtype: StDtype,
    pub bytes: Vec<u8>,
}

impl TensorData {
    pub fn new<T: Dtype>(name: impl Into<String>, shape: &[usize], data: &[T]) -> TensorData {
        assert_eq!(
            shape.iter().product::<usize>(),
            data.len(),
            "tensor shape and data disagree"
        );
        let mut bytes = Vec::with_capacity(std::mem::size_of_val(data));
        for &v in data {
            v.write_le(&mut bytes);
        }
        TensorData {
            name: name.into(),
            shape: shape.to_vec(),
            dtype: T::DTYPE,
            bytes,
        }
    }

    pub fn scalar_i64(name: impl Into<String>, value: i64) -> TensorData {
        TensorData {
            name: name.into(),
            shape: Vec::new(),
            dtype: StDtype::I64,
            bytes: value.to_le_bytes().to_vec(),
        }
    }
}

fn io_error(path: &Path, source: std::io::Error) -> SerializeError {
    SerializeError::Io {
        file: path.display().to_string(),
        source,
    }
}

/// Serialises tensors (sorted by name inside the file, as safetensors requires).
pub fn to_bytes(
    tensors: &[TensorData],
    metadata: &HashMap<String, String>,
) -> Result<Vec<u8>, SerializeError> {
    let views = tensors
        .iter()
        .map(|t| {
            TensorView::new(t.dtype, t.shape.clone(), &t.bytes)
                .map(|v| (t.name.clone(), v))
                .map_err(|e| SerializeError::Invalid {
                    file: t.name.clone(),
                    reason: format!("{e:?}"),
                })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let meta = (!metadata.is_empty()).then(|| metadata.clone());
    safetensors::serialize(views, &meta).map_err(|e| SerializeError::Invalid {
        file: "<memory>".into(),
        reason: format!("{e:?}"),
    })
}

/// Writes `bytes` to `path` through a temporary file in the same folder and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SerializeError> {
    crate::files::write_atomic(path, bytes).map_err(|e| io_error(path, e))
}

pub fn save(
    path: &Path,
    tensors: &[TensorData],
    metadata: &HashMap<String, String>,
) -> Result<(), SerializeError> {
    let bytes = to_bytes(tensors, metadata)?;
    write_atomic(path, &bytes)
}

/// A safetensors file read into memory and validated as a whole.
pub struct Loaded {
    file: String,
    bytes: Vec<u8>,
}

impl Loaded {
    pub fn read(path: &Path) -> Result<Loaded, SerializeError> {
        let bytes = fs::read(path).map_err(|e| io_error(path, e))?;
        Loaded::from_bytes(path.display().to_string(), bytes)
    }

    pub fn from_bytes(file: String, bytes: Vec<u8>) -> Result<Loaded, SerializeError> {
        SafeTensors::deserialize(&bytes).map_err(|e| SerializeError::Corrupt {
            file: file.clone(),
            reason: format!("{e:?}"),
        })?;
        Ok(Loaded { file, bytes })
    }

    pub fn file(&self) -> &str {
        &self.file
    }

    fn tensors(&self) -> SafeTensors<'_> {
        SafeTensors::deserialize(&self.bytes).expect("validated when read")
    }

    pub fn names(&self) -> Vec<String> {
        let mut names: Vec<String> = self.tensors().names().into_iter().cloned().collect();
        names.sort();
        names
    }

    pub fn metadata(&self) -> HashMap<String, String> {
        SafeTensors::read_metadata(&self.bytes)
            .ok()
            .and_then(|(_, m)| m.metadata().clone())
            .unwrap_or_default()
    }

    pub fn contains(&self, name: &str) -> bool {
        self.tensors().tensor(name).is_ok()
    }

    /// The shape of tensor `name`, whatever its dtype.
    pub fn shape(&self, name: &str) -> Result<Vec<usize>, SerializeError> {
        let tensors = self.tensors();
        let view = tensors.tensor(name).map_err(|_| SerializeError::Missing {
            file: self.file.clone(),
            tensor: name.to_string(),
        })?;
        Ok(view.shape().to_vec())
    }

    /// The tensor `name`, which must have dtype `T` and exactly `shape`.
    pub fn tensor<T: Dtype>(&self, name: &str, shape: &[usize]) -> Result<Vec<T>, SerializeError> {
        let tensors = self.tensors();
        let view = tensors.tensor(name).map_err(|_| SerializeError::Missing {
            file: self.file.clone(),
            tensor: name.to_string(),
        })?;
        if view.dtype() != T::DTYPE {
            return Err(SerializeError::Dtype {
                file: self.file.clone(),
                tensor: name.to_string(),
                expected: format!("{:?}", T::DTYPE),
                found: format!("{:?}", view.dtype()),
            });
        }
        if view.shape() != shape {
            return Err(SerializeError::Shape {
                file: self.file.clone(),
                tensor: name.to_string(),
                expected: shape.to_vec(),
                found: view.shape().to_vec(),
            });
        }
        let width = std::mem::size_of::<T>();
        Ok(view.data().chunks_exact(width).map(T::read_le).collect())
    }

    /// An optional int64 scalar (PyTorch's `num_batches_tracked`).
    pub fn optional_i64(&self, name: &str) -> Result<Option<i64>, SerializeError> {
        let tensors = self.tensors();
        let Ok(view) = tensors.tensor(name) else {
            return Ok(None);
        };
        if view.dtype() != StDtype::I64 || view.data().len() != 8 {
            return Err(SerializeError::Dtype {
                file: self.file.clone(),
                tensor: name.to_string(),
                expected: "I64 scalar".into(),
                found: format!("{:?} {:?}", view.dtype(), view.shape()),
            });
        }
        Ok(Some(i64::from_le_bytes(
            view.data().try_into().expect("8 bytes"),
        )))
    }

    /// The first tensor (by name) of a float dtype holding a NaN or an infinity.
    pub fn first_non_finite(&self) -> Option<String> {
        let tensors = self.tensors();
        self.names().into_iter().find(|name| {
            let view = tensors.tensor(name).expect("listed");
            match view.dtype() {
                StDtype::F32 => view
                    .data()
                    .chunks_exact(4)
                    .any(|b| !f32::from_le_bytes(b.try_into().expect("4 bytes")).is_finite()),
                StDtype::F64 => view
                    .data()
                    .chunks_exact(8)
                    .any(|b| !f64::from_le_bytes(b.try_into().expect("8 bytes")).is_finite()),
                _ => false,
            }
        })
    }

    pub fn invalid(&self, reason: impl Into<String>) -> SerializeError {
        SerializeError::Invalid {
            file: self.file.clone(),
            reason: reason.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_every_refusal_names_the_tensor() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.safetensors");
        let tensors = vec![
            TensorData::new("fc1.weight", &[2, 3], &[1.0f32, 2.0, 3.0, 4.0, 5.0, 6.0]),
            TensorData::new("fc1.bias", &[2], &[0.5f32, -0.5]),
            TensorData::scalar_i64("bn1.num_batches_tracked", 7),
        ];
        let meta = HashMap::from([("format".to_string(), "pt".to_string())]);
        save(&path, &tensors, &meta).unwrap();
        let loaded = Loaded::read(&path).unwrap();
        assert_eq!(
            loaded.tensor::<f32>("fc1.bias", &[2]).unwrap(),
            vec![0.5, -0.5]
        );
        assert_eq!(
            loaded.optional_i64("bn1.num_batches_tracked").unwrap(),
            Some(7)
        );
        assert_eq!(
            loaded.optional_i64("bn2.num_batches_tracked").unwrap(),
            None
        );
        assert_eq!(
            loaded.metadata().get("format").map(String::as_str),
            Some("pt")
        );
        let err = loaded
            .tensor::<f32>("fc2.weight", &[2, 3])
            .unwrap_err()
            .to_string();
        assert!(err.contains("'fc2.weight' is missing"), "{err}");
        let err = loaded
            .tensor::<f32>("fc1.weight", &[3, 2])
            .unwrap_err()
            .to_string();
        assert!(err.contains("'fc1.weight' has shape [2, 3]"), "{err}");
        let err = loaded
            .tensor::<f64>("fc1.weight", &[2, 3])
            .unwrap_err()
            .to_string();
        assert!(err.contains("'fc1.weight' has dtype F32"), "{err}");

        let bytes = std::fs::read(&path).unwrap();
        let cut = dir.path().join("cut.safetensors");
        std::fs::write(&cut, &bytes[..bytes.len() - 5]).unwrap();
        let err = Loaded::read(&cut).err().unwrap().to_string();
        assert!(
            err.contains("cut.safetensors") && err.contains("not a valid safetensors"),
            "{err}"
        );
        // No temporary files left behind.
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names.len(), 2, "{names:?}");
    }
}
