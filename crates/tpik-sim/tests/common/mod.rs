//! Reading a log back: each message decoded by reflection from the protobuf schema its channel
//! carries (prost-reflect, not the SDK that wrote it), as JSON for the assertions, with
//! Foxglove's names for times ({sec, nsec}).

use prost_reflect::{DescriptorPool, DynamicMessage, MessageDescriptor, ReflectMessage, Value};
use serde_json::{Map, Value as Json, json};

/// The message of `schema` (a protobuf FileDescriptorSet naming `name`) in `data`, as JSON:
/// every field of its descriptor, set or not (proto3 leaves defaults out of the bytes).
pub fn decode(name: &str, schema: &[u8], data: &[u8]) -> Json {
    let pool = DescriptorPool::decode(schema).expect("the schema is a FileDescriptorSet");
    let descriptor = pool
        .get_message_by_name(name)
        .unwrap_or_else(|| panic!("the schema defines no {name}"));
    let message = DynamicMessage::decode(descriptor, data).expect("the message decodes");
    to_json(&message)
}

fn to_json(message: &DynamicMessage) -> Json {
    let descriptor: MessageDescriptor = message.descriptor();
    if matches!(
        descriptor.full_name(),
        "google.protobuf.Timestamp" | "google.protobuf.Duration"
    ) {
        let get = |n: &str| value(&message.get_field_by_name(n).expect("a time field"));
        return json!({ "sec": get("seconds"), "nsec": get("nanos") });
    }
    let mut out = Map::new();
    for field in descriptor.fields() {
        out.insert(field.name().into(), value(&message.get_field(&field)));
    }
    Json::Object(out)
}

fn value(v: &Value) -> Json {
    match v {
        Value::Bool(b) => json!(b),
        Value::I32(x) => json!(x),
        Value::I64(x) => json!(x),
        Value::U32(x) => json!(x),
        Value::U64(x) => json!(x),
        Value::F32(x) => json!(x),
        Value::F64(x) => json!(x),
        Value::String(s) => json!(s),
        Value::Bytes(b) => json!(b.to_vec()),
        Value::EnumNumber(n) => json!(n),
        Value::Message(m) => to_json(m),
        Value::List(items) => Json::Array(items.iter().map(value).collect()),
        Value::Map(_) => panic!("no map field in tpik's logs"),
    }
}
