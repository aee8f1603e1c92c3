//! [`read_ms_project_xml`]: the tasks of a Microsoft Project XML (MSPDI) file.

use super::{
    element_from_task_name, looks_like_global_id, MsProjectOptions, ScheduleError,
    ScheduledActivity,
};
use crate::utc::parse_datetime_ns;
use quick_xml::events::Event;
use quick_xml::{Reader, XmlVersion};

/// A `<Task>` as read: its fields' text and its extended attributes `(FieldID, Value)`.
#[derive(Debug, Default)]
struct Task {
    fields: Vec<(String, String)>,
    attributes: Vec<(String, String)>,
    attribute: (String, String),
}

impl Task {
    fn field(&self, name: &str) -> Option<&str> {
        self.fields
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.trim())
    }

    fn attribute(&self, field_id: &str) -> Option<&str> {
        self.attributes
            .iter()
            .find(|(id, _)| id.trim() == field_id)
            .map(|(_, v)| v.trim())
    }
}

/// The element a task is linked to, by the rules of the module docs.
fn element_of(task: &Task, name: &str, options: &MsProjectOptions) -> Option<String> {
    let linked = match &options.element_field_id {
        Some(id) => task.attribute(id).filter(|v| !v.is_empty()),
        None => task
            .attributes
            .iter()
            .map(|(_, v)| v.trim())
            .find(|v| looks_like_global_id(v)),
    };
    linked
        .map(str::to_owned)
        .or_else(|| element_from_task_name(name))
}

/// The activity of a finished task, `None` for summary, null and unlinked tasks.
fn activity(
    task: &Task,
    number: usize,
    line: usize,
    options: &MsProjectOptions,
) -> Result<Option<ScheduledActivity>, ScheduleError> {
    let uid = task.field("UID").unwrap_or_default();
    let bad = |reason: String| ScheduleError::BadTask {
        task: number,
        uid: uid.to_owned(),
        line,
        reason,
    };
    if task.field("Summary") == Some("1") || task.field("IsNull") == Some("1") {
        return Ok(None);
    }
    let name = task.field("Name").unwrap_or_default();
    let Some(element) = element_of(task, name, options) else {
        return Ok(None);
    };
    let time = |field: &str| {
        let text = task
            .field(field)
            .ok_or_else(|| bad(format!("no {field}")))?;
        parse_datetime_ns(text).map_err(|e| bad(format!("{field}: {e}")))
    };
    let (start, finish) = (time("Start")?, time("Finish")?);
    if finish < start {
        return Err(bad("Finish is before Start".into()));
    }
    let height = match options
        .height_field_id
        .as_deref()
        .and_then(|id| task.attribute(id))
    {
        None | Some("") => None,
        Some(text) => match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Some(v),
            _ => return Err(bad(format!("planned height `{text}` is not a number"))),
        },
    };
    Ok(Some(ScheduledActivity {
        activity_id: uid.to_owned(),
        name: name.to_owned(),
        element,
        planned_start_ns: start,
        planned_finish_ns: finish,
        planned_height_m: height,
    }))
}

/// Where the reader is: the element path below the document root, by local name.
fn at(path: &[String], want: &[&str]) -> bool {
    path.len() == want.len() && path.iter().zip(want).all(|(p, w)| p == w)
}

/// Reads the tasks of an MSPDI document (`Project/Tasks/Task`, any namespace prefix) that are
/// not summaries and are linked to an element (see [`MsProjectOptions`] and
/// [`element_from_task_name`]), in file order. `Start`/`Finish` without an offset are UTC.
///
/// # Errors
/// [`ScheduleError::Syntax`] for malformed XML or a root other than `Project`,
/// [`ScheduleError::BadTask`] for a linked task without a readable `Start`/`Finish`, with
/// `Finish` before `Start`, or with a planned height that is not a number.
pub fn read_ms_project_xml(
    text: &str,
    options: &MsProjectOptions,
) -> Result<Vec<ScheduledActivity>, ScheduleError> {
    let mut reader = Reader::from_str(text);
    let line_at = |pos: u64| {
        let upto = text
            .as_bytes()
            .get(..pos as usize)
            .unwrap_or(text.as_bytes());
        1 + upto.iter().filter(|&&b| b == b'\n').count()
    };
    let syntax = |line, reason: String| ScheduleError::Syntax { line, reason };
    let (mut path, mut out) = (Vec::<String>::new(), Vec::new());
    let (mut task, mut tasks_seen, mut value) = (Task::default(), 0, String::new());
    loop {
        let event = reader
            .read_event()
            .map_err(|e| syntax(line_at(reader.error_position()), e.to_string()))?;
        let line = line_at(reader.buffer_position());
        match event {
            Event::Start(e) => {
                let name = e.local_name().as_ref().to_owned();
                if path.is_empty() && name != "Project" {
                    return Err(syntax(
                        line,
                        format!("root is <{name}>, not an MSPDI <Project>"),
                    ));
                }
                path.push(name);
                value.clear();
                if at(&path, &["Project", "Tasks", "Task"]) {
                    task = Task::default();
                }
            }
            Event::Text(t) => value.push_str(&t.xml_content(XmlVersion::Implicit1_0)),
            Event::CData(c) => value.push_str(&c.into_inner()),
            Event::GeneralRef(r) => {
                let entity = r.xml_content(XmlVersion::Implicit1_0);
                match r.resolve_char_ref() {
                    Ok(Some(c)) => value.push(c),
                    _ => match quick_xml::escape::resolve_predefined_entity(&entity) {
                        Some(s) => value.push_str(s),
                        None => return Err(syntax(line, format!("unknown entity &{entity};"))),
                    },
                }
            }
            Event::End(_) => {
                let path_now: Vec<&str> = path.iter().map(String::as_str).collect();
                match path_now.as_slice() {
                    ["Project", "Tasks", "Task"] => {
                        tasks_seen += 1;
                        let done = std::mem::take(&mut task);
                        out.extend(activity(&done, tasks_seen, line, options)?);
                    }
                    ["Project", "Tasks", "Task", "ExtendedAttribute"] => {
                        task.attributes.push(std::mem::take(&mut task.attribute));
                    }
                    ["Project", "Tasks", "Task", "ExtendedAttribute", "FieldID"] => {
                        task.attribute.0 = std::mem::take(&mut value);
                    }
                    ["Project", "Tasks", "Task", "ExtendedAttribute", "Value"] => {
                        task.attribute.1 = std::mem::take(&mut value);
                    }
                    ["Project", "Tasks", "Task", field] => {
                        task.fields
                            .push(((*field).to_owned(), std::mem::take(&mut value)));
                    }
                    _ => {}
                }
                path.pop();
                value.clear();
            }
            Event::Eof => break,
            _ => {}
        }
    }
    match path.is_empty() {
        true => Ok(out),
        false => Err(syntax(
            line_at(reader.buffer_position()),
            "unexpected end of document".into(),
        )),
    }
}

#[cfg(test)]
mod tests;
