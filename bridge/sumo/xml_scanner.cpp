#include "bridge/sumo/xml_scanner.hpp"

#include <algorithm>
#include <cstdint>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace intentloop {
namespace {

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }

// What ends a name: XML's delimiters, quotes, and NUL (which no name has).
bool ends_name(char c) {
  return is_space(c) || c == '/' || c == '>' || c == '=' || c == '<' || c == '"' || c == '\'' || c == '\0' || c == '?';
}

char* skip_space(char* p, const char* end) {
  while (p != end && is_space(*p)) ++p;
  return p;
}

// The first `quote` or '&' in [p, end), or end. Shapes are most of a net's
// bytes, so sixteen at a time where the CPU has SSE2 (every x86-64 does).
char* find_quote_or_reference(char* p, const char* end, char quote) {
#if defined(__SSE2__)
  const __m128i quotes = _mm_set1_epi8(quote), ampersands = _mm_set1_epi8('&');
  while (end - p >= 16) {
    const __m128i chunk = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
    const int hits = _mm_movemask_epi8(_mm_or_si128(_mm_cmpeq_epi8(chunk, quotes), _mm_cmpeq_epi8(chunk, ampersands)));
    if (hits != 0) return p + __builtin_ctz(static_cast<unsigned>(hits));
    p += 16;
  }
#endif
  while (p != end && *p != quote && *p != '&') ++p;
  return p;
}

// UTF-8 of a code point (1 to 0x10FFFF) at w; returns the end.
char* put_utf8(char* w, std::uint32_t cp) {
  auto byte = [](std::uint32_t b) { return static_cast<char>(static_cast<unsigned char>(b)); };
  if (cp < 0x80) {
    *w++ = byte(cp);
  } else if (cp < 0x800) {
    *w++ = byte(0xC0 | (cp >> 6));
    *w++ = byte(0x80 | (cp & 0x3F));
  } else if (cp < 0x10000) {
    *w++ = byte(0xE0 | (cp >> 12));
    *w++ = byte(0x80 | ((cp >> 6) & 0x3F));
    *w++ = byte(0x80 | (cp & 0x3F));
  } else {
    *w++ = byte(0xF0 | (cp >> 18));
    *w++ = byte(0x80 | ((cp >> 12) & 0x3F));
    *w++ = byte(0x80 | ((cp >> 6) & 0x3F));
    *w++ = byte(0x80 | (cp & 0x3F));
  }
  return w;
}

// The code point of "#65" or "#x41", or 0 if `digits` is not one.
std::uint32_t character_reference(std::string_view digits) {
  if (digits.size() < 2 || digits[0] != '#') return 0;
  const bool hex = digits[1] == 'x';
  digits.remove_prefix(hex ? 2 : 1);
  if (digits.empty() || digits.size() > 8) return 0;
  std::uint32_t cp = 0;
  for (const char c : digits) {
    std::uint32_t d = 0;
    if (c >= '0' && c <= '9') d = static_cast<std::uint32_t>(c - '0');
    else if (hex && c >= 'a' && c <= 'f') d = static_cast<std::uint32_t>(c - 'a' + 10);
    else if (hex && c >= 'A' && c <= 'F') d = static_cast<std::uint32_t>(c - 'A' + 10);
    else return 0;
    cp = cp * (hex ? 16 : 10) + d;
  }
  return cp <= 0x10FFFF ? cp : 0;
}

// Decodes the reference at r ('&') to w; returns where reading goes on. An
// unknown one stays as it is, as pugixml leaves it.
char* decode_reference(char* r, const char* end, char*& w) {
  const char* semicolon = static_cast<const char*>(std::memchr(r, ';', static_cast<std::size_t>(std::min<std::ptrdiff_t>(end - r, 12))));
  if (semicolon != nullptr) {
    const std::string_view body(r + 1, static_cast<std::size_t>(semicolon - r - 1));
    char named = 0;
    if (body == "lt") named = '<';
    else if (body == "gt") named = '>';
    else if (body == "amp") named = '&';
    else if (body == "quot") named = '"';
    else if (body == "apos") named = '\'';
    if (named != 0) {
      *w++ = named;
      return const_cast<char*>(semicolon) + 1;
    }
    if (const std::uint32_t cp = character_reference(body); cp != 0) {
      w = put_utf8(w, cp);
      return const_cast<char*>(semicolon) + 1;
    }
  }
  *w++ = '&';
  return r + 1;
}

}  // namespace

XmlScanner::XmlScanner(std::span<char> text) : begin_(text.data()), end_(text.data() + text.size()), p_(begin_) {
  if (end_ - p_ >= 3 && std::memcmp(p_, "\xEF\xBB\xBF", 3) == 0) p_ += 3;  // a UTF-8 byte-order mark
  open_.reserve(16);
  attributes_.reserve(16);
}

void XmlScanner::fail(const char* at, const std::string& what) const {
  throw XmlError(static_cast<std::size_t>(at - begin_), what);
}

XmlScanner::Event XmlScanner::next() {
  if (close_pending_) {
    close_pending_ = false;
    name_ = open_.back().name.data();
    offset_ = open_.back().offset;
    open_.pop_back();
    return Event::close;
  }
  for (;;) {
    char* lt = static_cast<char*>(std::memchr(p_, '<', static_cast<std::size_t>(end_ - p_)));
    if (lt == nullptr) {
      if (!open_.empty()) fail(begin_ + open_.back().offset, "<" + std::string(open_.back().name) + "> is not closed");
      if (!root_seen_) fail(end_, "no root element");
      p_ = end_;
      return Event::end;
    }
    if (end_ - lt < 2) fail(lt, "the text ends inside a tag");
    if (lt[1] == '/') return end_tag(lt);
    if (lt[1] == '?' || lt[1] == '!') {
      skip_markup(lt);
      continue;
    }
    return start_tag(lt);
  }
}

char* XmlScanner::read_name(char* p, const char* what) {
  char* name = p;
  while (p != end_ && !ends_name(*p)) ++p;
  if (p == name) fail(p, std::string("expected the name of ") + what);
  if (p == end_) fail(p, "the text ends inside a tag");
  return p;
}

char* XmlScanner::read_value(char* value) {
  const char quote = value[-1];
  char* r = find_quote_or_reference(value, end_, quote);
  char* w = r;  // decoding writes behind reading: a reference is never shorter than what it stands for
  while (r != end_ && *r != quote) {
    r = decode_reference(r, end_, w);
    char* const run_end = find_quote_or_reference(r, end_, quote);
    std::memmove(w, r, static_cast<std::size_t>(run_end - r));
    w += run_end - r;
    r = run_end;
  }
  if (r == end_) fail(value - 1, "an attribute value is not closed");
  *w = '\0';
  return r + 1;
}

XmlScanner::Event XmlScanner::start_tag(char* at) {
  if (root_seen_ && open_.empty()) fail(at, "a second root element");
  char* const name = at + 1;
  char* const name_end = read_name(name, "an element");
  attributes_.clear();
  char* p = name_end;
  for (;;) {
    char* next = skip_space(p, end_);
    if (next == end_) fail(at, "the text ends inside <" + std::string(name, name_end) + ">");
    if (*next == '>' || *next == '/') {
      if (*next == '/') {
        if (end_ - next < 2 || next[1] != '>') fail(next, "expected '/>'");
        close_pending_ = true;
        ++next;
      }
      p_ = next + 1;
      break;
    }
    if (next == p) fail(p, "unexpected '" + std::string(1, *p) + "' in <" + std::string(name, name_end) + ">");
    char* const attribute = next;
    char* const attribute_end = read_name(attribute, "an attribute");
    char* eq = skip_space(attribute_end, end_);
    if (eq == end_ || *eq != '=') fail(attribute_end, "attribute '" + std::string(attribute, attribute_end) + "' has no '='");
    char* quote = skip_space(eq + 1, end_);
    if (quote == end_ || (*quote != '"' && *quote != '\'')) {
      fail(quote, "the value of attribute '" + std::string(attribute, attribute_end) + "' is not quoted");
    }
    p = read_value(quote + 1);
    *attribute_end = '\0';  // read past: it was the '=' or a space
    attributes_.push_back({attribute, quote + 1});
  }
  const std::string_view name_view(name, static_cast<std::size_t>(name_end - name));
  *name_end = '\0';  // read past: a space, the '/' or the '>'
  name_ = name;
  offset_ = static_cast<std::size_t>(at - begin_);
  open_.push_back({name_view, offset_});
  root_seen_ = true;
  return Event::open;
}

XmlScanner::Event XmlScanner::end_tag(char* at) {
  char* const name = at + 2;
  char* const name_end = read_name(name, "an element");
  const std::string_view closing(name, static_cast<std::size_t>(name_end - name));
  char* p = skip_space(name_end, end_);
  if (p == end_ || *p != '>') fail(p, "expected '>' after </" + std::string(closing));
  if (open_.empty()) fail(at, "</" + std::string(closing) + "> closes no element");
  if (open_.back().name != closing) {
    fail(at, "</" + std::string(closing) + "> does not close <" + std::string(open_.back().name) + ">");
  }
  name_ = open_.back().name.data();
  offset_ = static_cast<std::size_t>(at - begin_);
  open_.pop_back();
  p_ = p + 1;
  return Event::close;
}

void XmlScanner::skip_markup(char* at) {
  const std::string_view rest(at, static_cast<std::size_t>(end_ - at));
  auto skip_past = [&](std::string_view opening, std::string_view closing, const char* what) {
    const std::size_t found = rest.find(closing, opening.size());
    if (found == std::string_view::npos) fail(at, std::string(what) + " is not closed");
    p_ = at + found + closing.size();
  };
  if (rest.starts_with("<?")) return skip_past("<?", "?>", "a processing instruction");
  if (rest.starts_with("<!--")) return skip_past("<!--", "-->", "a comment");
  if (rest.starts_with("<![CDATA[")) {
    if (open_.empty()) fail(at, "CDATA outside the root element");
    return skip_past("<![CDATA[", "]]>", "a CDATA section");
  }
  if (rest.starts_with("<!DOCTYPE")) {
    int brackets = 0;  // the internal subset's [...] may hold '>'
    for (char* p = at + 9; p != end_; ++p) {
      if (*p == '[') ++brackets;
      else if (*p == ']') --brackets;
      else if (*p == '>' && brackets <= 0) {
        p_ = p + 1;
        return;
      }
    }
    fail(at, "the DOCTYPE is not closed");
  }
  fail(at, "unknown markup '" + std::string(rest.substr(0, 2)) + "'");
}

}  // namespace intentloop
