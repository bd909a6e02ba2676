//! PyTorch checkpoints (`torch.save`: a zip archive holding `ARCHIVE/data.pkl`, a pickle of the
//! saved object, and `ARCHIVE/data/KEY`, the raw bytes of each tensor storage), read with bounded
//! resources whatever the file holds.
//!
//! The pickle is run by a small machine that knows only what a state dict needs (containers,
//! numbers, strings, `torch._utils._rebuild_tensor_v2`, `_rebuild_parameter`,
//! `collections.OrderedDict` and persistent storage ids) and builds no other object: every
//! length is checked against the bytes that remain, values live in one flat arena (so sharing
//! through the memo costs nothing and no nesting can overflow the stack on drop), and a tensor's
//! extent is checked against its storage entry before any tensor is made. Nothing is executed.

use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

use candle_core::{DType, Device, Tensor};

use crate::nets::NetsError;

/// Tensors of the dict under `key` of the root dict of the checkpoint `path` (the root dict itself
/// when `key` is `None`), by name; entries that are not tensors are skipped.
///
/// # Errors
/// [`NetsError::File`] when `path` cannot be read; [`NetsError::BadFile`] naming `path` when it is
/// not such a checkpoint: not a zip archive, no `data.pkl`, a pickle that is malformed or uses what
/// a state dict does not, no dict under `key`, a tensor that is not contiguous or lies beyond its
/// storage, a storage entry that is missing, compressed or larger than the file, storages or
/// tensors that add up to more bytes than the file (aliased entries, overlapping views).
pub fn read_state_dict(path: &Path, key: Option<&str>) -> Result<Vec<(String, Tensor)>, NetsError> {
    let bad = |message: String| NetsError::BadFile {
        path: path.to_path_buf(),
        message,
    };
    let file = std::fs::File::open(path).map_err(|e| crate::io::FileError::io(path, e))?;
    let file_len = file
        .metadata()
        .map_err(|e| crate::io::FileError::io(path, e))?
        .len();
    let mut zip = zip::ZipArchive::new(std::io::BufReader::new(file))
        .map_err(|e| bad(format!("not a PyTorch checkpoint (zip archive): {e}")))?;
    let pkl_name = (0..zip.len())
        .filter_map(|k| zip.name_for_index(k))
        .find(|n| n.ends_with("data.pkl") && !n.contains("/data/"))
        .map(str::to_string)
        .ok_or_else(|| bad("not a PyTorch checkpoint: no data.pkl in the archive".into()))?;
    let prefix = pkl_name.trim_end_matches("data.pkl").to_string();
    let pickle = read_entry(&mut zip, &pkl_name, file_len).map_err(bad)?;
    let mut machine = Machine::default();
    let root = machine
        .run(&pickle)
        .map_err(|e| bad(format!("{pkl_name}: {e}")))?;
    let dict = match key {
        None => root,
        Some(k) => machine
            .dict_get(root, k)
            .ok_or_else(|| bad(format!("{pkl_name}: no dict under `{k}`")))?,
    };
    let Node::Dict(entries) = &machine.nodes[dict] else {
        return Err(bad(format!(
            "{pkl_name}: `{}` is not a dict",
            key.unwrap_or("the root")
        )));
    };
    // A storage is read once however many tensors view it, and a tensor made once however many
    // entries (through the memo) name it: the entries then share it. Neither the storages read
    // nor the tensors made may add up to more bytes than the file holds (zip entries aliasing one
    // stored entry, or overlapping views of one storage, would otherwise multiply it).
    let mut storages: HashMap<String, Vec<u8>> = HashMap::new();
    let mut tensors: HashMap<Id, Tensor> = HashMap::new();
    let (mut storage_bytes, mut tensor_bytes) = (0u64, 0u64);
    let mut out = Vec::new();
    for &(k, v) in entries {
        let (Node::Str(name), Node::Tensor(t)) = (&machine.nodes[k], &machine.nodes[v]) else {
            continue;
        };
        if let Some(tensor) = tensors.get(&v) {
            out.push((name.clone(), tensor.clone()));
            continue;
        }
        let Node::Storage(s) = &machine.nodes[t.storage] else {
            return Err(bad(format!("{pkl_name}: tensor `{name}` has no storage")));
        };
        if !storages.contains_key(&s.key) {
            let entry = format!("{prefix}data/{}", s.key);
            let bytes = read_entry(&mut zip, &entry, file_len).map_err(bad)?;
            storage_bytes += bytes.len() as u64;
            if storage_bytes > file_len {
                return Err(bad(format!(
                    "{entry}: the storages read add up to {storage_bytes} bytes, more than the \
                     file's {file_len} (entries alias one another)"
                )));
            }
            storages.insert(s.key.clone(), bytes);
        }
        let bytes = &storages[&s.key];
        let tensor = t
            .tensor(s, bytes)
            .map_err(|e| bad(format!("tensor `{name}`: {e}")))?;
        tensor_bytes += (tensor.elem_count() * tensor.dtype().size_in_bytes()) as u64;
        if tensor_bytes > file_len {
            return Err(bad(format!(
                "tensor `{name}`: the tensors add up to {tensor_bytes} bytes, more than the file's \
                 {file_len} (views overlap in their storages)"
            )));
        }
        tensors.insert(v, tensor.clone());
        out.push((name.clone(), tensor));
    }
    Ok(out)
}

/// The bytes of the stored (uncompressed) entry `name`, at most the file's length.
fn read_entry<R: Read + std::io::Seek>(
    zip: &mut zip::ZipArchive<R>,
    name: &str,
    file_len: u64,
) -> Result<Vec<u8>, String> {
    let entry = zip
        .by_name(name)
        .map_err(|e| format!("entry {name}: {e}"))?;
    if entry.compression() != zip::CompressionMethod::Stored {
        return Err(format!(
            "entry {name} is compressed ({}); torch.save stores entries",
            entry.compression()
        ));
    }
    let size = entry.size();
    if size > file_len {
        return Err(format!(
            "entry {name} declares {size} bytes in a file of {file_len}"
        ));
    }
    let mut bytes = Vec::new();
    entry
        .take(size)
        .read_to_end(&mut bytes)
        .map_err(|e| format!("entry {name}: {e}"))?;
    if bytes.len() as u64 != size {
        return Err(format!("entry {name}: {} of its {size} bytes", bytes.len()));
    }
    Ok(bytes)
}

/// An index into [`Machine::nodes`].
type Id = usize;

/// A tensor storage: `torch.FloatStorage` etc., its entry key and its element count.
#[derive(Debug)]
struct Storage {
    dtype: DType,
    key: String,
    elements: usize,
}

/// A view of a storage (`_rebuild_tensor_v2`'s arguments).
#[derive(Debug)]
struct TensorView {
    storage: Id,
    offset: usize,
    size: Vec<usize>,
    stride: Vec<usize>,
}

impl TensorView {
    /// The tensor: row-major contiguous, within the storage's declared elements and its bytes.
    fn tensor(&self, s: &Storage, bytes: &[u8]) -> Result<Tensor, String> {
        let mut expected = 1usize;
        for (k, (&n, &st)) in self.size.iter().zip(&self.stride).enumerate().rev() {
            if n > 1 && st != expected {
                return Err(format!(
                    "not contiguous (stride {st} in dimension {k}, {expected} expected)"
                ));
            }
            expected = expected
                .checked_mul(n)
                .ok_or("its size overflows".to_string())?;
        }
        let count = expected;
        let end = self
            .offset
            .checked_add(count)
            .ok_or("its extent overflows".to_string())?;
        let width = s.dtype.size_in_bytes();
        let byte_end = end
            .checked_mul(width)
            .ok_or("its extent overflows".to_string())?;
        if end > s.elements || byte_end > bytes.len() {
            return Err(format!(
                "elements {}..{end} of a storage of {} ({} bytes)",
                self.offset,
                s.elements,
                bytes.len()
            ));
        }
        let raw = &bytes[self.offset * width..byte_end];
        Tensor::from_raw_buffer(raw, s.dtype, &self.size, &Device::Cpu).map_err(|e| e.to_string())
    }
}

/// One pickled value.
#[derive(Debug)]
enum Node {
    None,
    Bool,
    Int(i64),
    Float,
    Str(String),
    Bytes,
    Tuple(Vec<Id>),
    List(Vec<Id>),
    Dict(Vec<(Id, Id)>),
    Global(String, String),
    Storage(Storage),
    Tensor(TensorView),
    /// Anything else a reduce or a new-object call makes (kept, never looked into).
    Opaque,
}

/// The pickle machine: its value arena, stack, marks and memo.
#[derive(Default)]
struct Machine {
    nodes: Vec<Node>,
    stack: Vec<Id>,
    marks: Vec<usize>,
    memo: HashMap<u64, Id>,
}

/// Reads the pickle's bytes with every length checked against what remains.
struct Cursor<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, n: u64) -> Result<&'a [u8], String> {
        let remain = self.bytes.len() - self.at;
        if n > remain as u64 {
            return Err(format!("{n} bytes wanted, {remain} remain"));
        }
        let s = &self.bytes[self.at..self.at + n as usize];
        self.at += n as usize;
        Ok(s)
    }

    fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }

    fn le(&mut self, n: u64) -> Result<u64, String> {
        let b = self.take(n)?;
        Ok(b.iter().rev().fold(0u64, |v, &x| (v << 8) | u64::from(x)))
    }

    fn line(&mut self) -> Result<String, String> {
        let rest = &self.bytes[self.at..];
        let n = rest
            .iter()
            .position(|&b| b == b'\n')
            .ok_or("a line without its end".to_string())?;
        let s = String::from_utf8_lossy(&rest[..n]).into_owned();
        self.at += n + 1;
        Ok(s)
    }

    fn text(&mut self, n: u64) -> Result<String, String> {
        String::from_utf8(self.take(n)?.to_vec()).map_err(|_| "a string that is not UTF-8".into())
    }
}

impl Machine {
    fn push(&mut self, node: Node) {
        self.nodes.push(node);
        self.stack.push(self.nodes.len() - 1);
    }

    fn pop(&mut self) -> Result<Id, String> {
        self.stack
            .pop()
            .ok_or_else(|| "pop from an empty stack".to_string())
    }

    fn pop_to_mark(&mut self) -> Result<Vec<Id>, String> {
        let m = self.marks.pop().ok_or("no mark on the stack")?;
        if m > self.stack.len() {
            return Err("a mark above the stack".into());
        }
        Ok(self.stack.split_off(m))
    }

    fn top(&self) -> Result<Id, String> {
        self.stack
            .last()
            .copied()
            .ok_or_else(|| "an empty stack".to_string())
    }

    fn int(&self, id: Id) -> Result<i64, String> {
        match self.nodes[id] {
            Node::Int(v) => Ok(v),
            _ => Err("an integer expected".into()),
        }
    }

    fn size(&self, id: Id, what: &str) -> Result<usize, String> {
        let v = self.int(id)?;
        usize::try_from(v).map_err(|_| format!("{what} {v} is negative"))
    }

    fn sizes(&self, id: Id, what: &str) -> Result<Vec<usize>, String> {
        match &self.nodes[id] {
            Node::Tuple(items) => items.iter().map(|&i| self.size(i, what)).collect(),
            _ => Err(format!("{what}: a tuple expected")),
        }
    }

    fn dict_get(&self, dict: Id, key: &str) -> Option<Id> {
        match &self.nodes[dict] {
            Node::Dict(entries) => entries
                .iter()
                .find(|(k, _)| matches!(&self.nodes[*k], Node::Str(s) if s == key))
                .map(|&(_, v)| v),
            _ => None,
        }
    }

    /// Runs the pickle to its STOP; returns the value left on the stack.
    fn run(&mut self, bytes: &[u8]) -> Result<Id, String> {
        let mut c = Cursor { bytes, at: 0 };
        loop {
            let at = c.at;
            let op = c.u8()?;
            self.step(op, &mut c)
                .map_err(|e| format!("opcode {op:#04x} at byte {at}: {e}"))?;
            if op == b'.' {
                return self.pop();
            }
        }
    }

    fn step(&mut self, op: u8, c: &mut Cursor<'_>) -> Result<(), String> {
        match op {
            0x80 => {
                c.u8()?; // PROTO
            }
            0x95 => {
                c.le(8)?; // FRAME: a size hint
            }
            b'.' => {} // STOP
            b'c' => {
                let module = global_name(c.line()?)?;
                let name = global_name(c.line()?)?;
                self.push(Node::Global(module, name));
            }
            0x93 => {
                let (name, module) = (self.pop()?, self.pop()?);
                let (Node::Str(m), Node::Str(n)) = (&self.nodes[module], &self.nodes[name]) else {
                    return Err("STACK_GLOBAL of non-strings".into());
                };
                let g = Node::Global(global_name(m.clone())?, global_name(n.clone())?);
                self.push(g);
            }
            b'K' => {
                let v = c.u8()?;
                self.push(Node::Int(i64::from(v)));
            }
            b'M' => {
                let v = c.le(2)?;
                self.push(Node::Int(v as i64));
            }
            b'J' => {
                let v = c.le(4)? as u32 as i32;
                self.push(Node::Int(i64::from(v)));
            }
            0x8a => {
                let n = c.u8()?;
                if n > 8 {
                    return Err(format!("a {n}-byte integer"));
                }
                let raw = c.le(u64::from(n))?;
                let v = if n == 0 {
                    0
                } else {
                    let shift = 64 - 8 * u32::from(n);
                    ((raw << shift) as i64) >> shift
                };
                self.push(Node::Int(v));
            }
            b'G' => {
                c.take(8)?;
                self.push(Node::Float);
            }
            b'X' => {
                let n = c.le(4)?;
                let s = c.text(n)?;
                self.push(Node::Str(s));
            }
            0x8c => {
                let n = u64::from(c.u8()?);
                let s = c.text(n)?;
                self.push(Node::Str(s));
            }
            0x8d => {
                let n = c.le(8)?;
                let s = c.text(n)?;
                self.push(Node::Str(s));
            }
            b'U' | b'C' => {
                let n = u64::from(c.u8()?);
                c.take(n)?;
                self.push(Node::Bytes);
            }
            b'T' | b'B' => {
                let n = c.le(4)?;
                c.take(n)?;
                self.push(Node::Bytes);
            }
            b'Q' => {
                let pid = self.pop()?;
                let storage = self.storage(pid)?;
                self.push(Node::Storage(storage));
            }
            b'(' => self.marks.push(self.stack.len()),
            b't' => {
                let items = self.pop_to_mark()?;
                self.push(Node::Tuple(items));
            }
            b')' => self.push(Node::Tuple(Vec::new())),
            0x85..=0x87 => {
                let n = usize::from(op - 0x84);
                if self.stack.len() < n {
                    return Err("too few values for a tuple".into());
                }
                let items = self.stack.split_off(self.stack.len() - n);
                self.push(Node::Tuple(items));
            }
            0x88 | 0x89 => self.push(Node::Bool),
            b'N' => self.push(Node::None),
            b']' => self.push(Node::List(Vec::new())),
            b'l' => {
                let items = self.pop_to_mark()?;
                self.push(Node::List(items));
            }
            b'a' => {
                let v = self.pop()?;
                let list = self.top()?;
                match &mut self.nodes[list] {
                    Node::List(items) => items.push(v),
                    _ => return Err("APPEND to a non-list".into()),
                }
            }
            b'e' => {
                let vs = self.pop_to_mark()?;
                let list = self.top()?;
                match &mut self.nodes[list] {
                    Node::List(items) => items.extend(vs),
                    _ => return Err("APPENDS to a non-list".into()),
                }
            }
            b'}' => self.push(Node::Dict(Vec::new())),
            b'd' => {
                let items = self.pop_to_mark()?;
                let pairs = pairs(&items)?;
                self.push(Node::Dict(pairs));
            }
            b's' => {
                let (v, k) = (self.pop()?, self.pop()?);
                self.set_items(&[k, v])?;
            }
            b'u' => {
                let items = self.pop_to_mark()?;
                self.set_items(&items)?;
            }
            b'R' => {
                let (args, callable) = (self.pop()?, self.pop()?);
                self.reduce(callable, args)?;
            }
            b'b' => {
                self.pop()?; // BUILD: the state is not needed
                self.top()?;
            }
            0x81 => {
                self.pop()?; // NEWOBJ: args, class
                self.pop()?;
                self.push(Node::Opaque);
            }
            b'h' => {
                let k = u64::from(c.u8()?);
                self.memo_get(k)?;
            }
            b'j' => {
                let k = c.le(4)?;
                self.memo_get(k)?;
            }
            b'q' => {
                let k = u64::from(c.u8()?);
                self.memo.insert(k, self.top()?);
            }
            b'r' => {
                let k = c.le(4)?;
                self.memo.insert(k, self.top()?);
            }
            0x94 => {
                let k = self.memo.len() as u64;
                self.memo.insert(k, self.top()?);
            }
            b'0' => {
                self.pop()?;
            }
            b'1' => {
                self.pop_to_mark()?;
            }
            b'2' => {
                let t = self.top()?;
                self.stack.push(t);
            }
            _ => return Err("not an opcode a state dict uses".into()),
        }
        Ok(())
    }

    fn memo_get(&mut self, k: u64) -> Result<(), String> {
        let id = *self
            .memo
            .get(&k)
            .ok_or_else(|| format!("memo entry {k} is not set"))?;
        self.stack.push(id);
        Ok(())
    }

    fn set_items(&mut self, items: &[Id]) -> Result<(), String> {
        let new = pairs(items)?;
        let dict = self.top()?;
        match &mut self.nodes[dict] {
            Node::Dict(entries) => entries.extend(new),
            _ => return Err("SETITEM on a non-dict".into()),
        }
        Ok(())
    }

    /// `('storage', torch.FloatStorage, key, location, elements)`.
    fn storage(&self, pid: Id) -> Result<Storage, String> {
        let Node::Tuple(items) = &self.nodes[pid] else {
            return Err("a persistent id that is not a tuple".into());
        };
        let [tag, class, key, _, elements] = items.as_slice() else {
            return Err(format!("a persistent id of {} items", items.len()));
        };
        if !matches!(&self.nodes[*tag], Node::Str(s) if s == "storage") {
            return Err("a persistent id that is not a storage".into());
        }
        let Node::Global(_, class) = &self.nodes[*class] else {
            return Err("a storage without its class".into());
        };
        let dtype = match class.as_str() {
            "FloatStorage" => DType::F32,
            "DoubleStorage" => DType::F64,
            "HalfStorage" => DType::F16,
            "BFloat16Storage" => DType::BF16,
            "LongStorage" => DType::I64,
            "ByteStorage" => DType::U8,
            other => return Err(format!("unsupported storage {other}")),
        };
        let Node::Str(key) = &self.nodes[*key] else {
            return Err("a storage key that is not a string".into());
        };
        if key.contains(['/', '\\']) || key.contains("..") {
            return Err(format!("a storage key {key:?} that is not a name"));
        }
        Ok(Storage {
            dtype,
            key: key.clone(),
            elements: self.size(*elements, "storage elements")?,
        })
    }

    fn reduce(&mut self, callable: Id, args: Id) -> Result<(), String> {
        let name = match &self.nodes[callable] {
            Node::Global(m, n) => format!("{m}.{n}"),
            _ => String::new(),
        };
        // Only the first arguments are read: a memoised tuple reduced again and again costs
        // nothing per call (cloning it would make the pickle's cost quadratic).
        let (count, head) = match &self.nodes[args] {
            Node::Tuple(items) => {
                let mut head = [0; 4];
                for (h, &i) in head.iter_mut().zip(items) {
                    *h = i;
                }
                (items.len(), head)
            }
            _ => (0, [0; 4]),
        };
        match name.as_str() {
            "torch._utils._rebuild_tensor_v2" | "torch._utils._rebuild_tensor" => {
                let [storage, offset, size, stride] = &head;
                if count < 4 {
                    return Err(format!("{name} with {count} arguments"));
                }
                if !matches!(self.nodes[*storage], Node::Storage(_)) {
                    return Err(format!("{name} without a storage"));
                }
                let size_v = self.sizes(*size, "size")?;
                let stride_v = self.sizes(*stride, "stride")?;
                if size_v.len() != stride_v.len() {
                    return Err(format!(
                        "{name}: {} sizes and {} strides",
                        size_v.len(),
                        stride_v.len()
                    ));
                }
                let view = TensorView {
                    storage: *storage,
                    offset: self.size(*offset, "offset")?,
                    size: size_v,
                    stride: stride_v,
                };
                self.push(Node::Tensor(view));
            }
            "torch._utils._rebuild_parameter" => {
                if count == 0 {
                    return Err(format!("{name} without arguments"));
                }
                self.stack.push(head[0]);
            }
            "collections.OrderedDict" => self.push(Node::Dict(Vec::new())),
            _ => self.push(Node::Opaque),
        }
        Ok(())
    }
}

/// The longest module or class name a global may have (PyTorch's are under 60 bytes): a longer
/// one is refused before it is copied, so a memoised name pushed again and again stays cheap.
const MAX_GLOBAL_NAME: usize = 256;

/// `name` when it is at most [`MAX_GLOBAL_NAME`] bytes.
fn global_name(name: String) -> Result<String, String> {
    if name.len() > MAX_GLOBAL_NAME {
        return Err(format!(
            "a global name of {} bytes (at most {MAX_GLOBAL_NAME})",
            name.len()
        ));
    }
    Ok(name)
}

/// `[k0, v0, k1, v1, ...]` as pairs.
fn pairs(items: &[Id]) -> Result<Vec<(Id, Id)>, String> {
    if items.len() % 2 != 0 {
        return Err("an odd number of dict items".into());
    }
    Ok(items.chunks_exact(2).map(|p| (p[0], p[1])).collect())
}
