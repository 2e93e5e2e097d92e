#pragma once
// A forward-only XML reader for the SUMO net reader: tags and their attributes
// one at a time, no tree. pugixml's tree of a city net was twice the file
// (Berlin: 11 MB for 5.4) and building it a quarter of `map info`
// (tests/bench/BENCHMARKS.md); the net reader needs each element once, as it
// passes.
//
// It reads well-formed XML 1.0 as SUMO writes it: the declaration, processing
// instructions, comments, a DOCTYPE, CDATA and character data (skipped), and
// elements with quoted attributes whose entity and character references it
// decodes. Like pugixml's in-place parse, it writes into the text: the NULs
// that end names and values, and decoded references.

#include <cstddef>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace intentloop {

/// Malformed XML, at a byte offset of the text.
class XmlError : public std::runtime_error {
 public:
  XmlError(std::size_t offset, const std::string& what) : std::runtime_error(what), offset_(offset) {}
  std::size_t offset() const { return offset_; }

 private:
  std::size_t offset_;
};

/// An attribute of the tag just read; both NUL-terminated inside the text.
struct XmlAttribute {
  const char* name;
  const char* value;
};

class XmlScanner {
 public:
  enum class Event { open, close, end };

  /// Reads `text` in place; it must outlive what the scanner returns.
  explicit XmlScanner(std::span<char> text);

  /// The next start tag (open; a self-closing one is then closed), end tag
  /// (close) or the end of the document. Throws XmlError.
  Event next();

  /// The element just opened or closed, NUL-terminated.
  const char* name() const { return name_; }
  /// Where its tag begins (the '<').
  std::size_t offset() const { return offset_; }
  /// The attributes of the element just opened, in order; valid until next().
  std::span<const XmlAttribute> attributes() const { return attributes_; }
  /// Elements open, the one just opened included (the root is at depth 1).
  std::size_t depth() const { return open_.size(); }

 private:
  struct Open {
    std::string_view name;
    std::size_t offset;
  };

  Event start_tag(char* at);
  Event end_tag(char* at);
  void skip_markup(char* at);  // <? ?>, <!-- -->, <![CDATA[ ]]>, <!DOCTYPE >
  char* read_name(char* p, const char* what);
  char* read_value(char* p);
  [[noreturn]] void fail(const char* at, const std::string& what) const;

  char* begin_;
  char* end_;
  char* p_;
  std::vector<Open> open_;
  std::vector<XmlAttribute> attributes_;
  const char* name_ = "";
  std::size_t offset_ = 0;
  bool close_pending_ = false;
  bool root_seen_ = false;
};

}  // namespace intentloop
