// A small RAII layer over SQLite: a database handle opened in WAL mode, and
// prepared statements with typed binds and reads. Every failure throws
// std::runtime_error carrying the database path, the SQL and SQLite's message.
//
// Not thread-safe: the owner serialises access (the coordinator holds its
// lock around every use).
#pragma once

#include <sqlite3.h>

#include <cstdint>
#include <optional>
#include <string>

namespace toda::server {

class SqliteStatement;

class SqliteDb {
 public:
  // Opens (creating if needed) the database at `path` with journal_mode=WAL,
  // synchronous=NORMAL, foreign keys on and a busy timeout.
  explicit SqliteDb(const std::string& path);
  ~SqliteDb();
  SqliteDb(const SqliteDb&) = delete;
  SqliteDb& operator=(const SqliteDb&) = delete;

  // Runs one or more statements that return no rows.
  void exec(const std::string& sql);
  SqliteStatement prepare(const std::string& sql);
  std::int64_t last_insert_rowid() const;
  const std::string& path() const { return path_; }
  sqlite3* handle() { return db_; }
  // The journal mode in effect ("wal").
  std::string journal_mode();

 private:
  friend class SqliteStatement;
  [[noreturn]] void fail(const std::string& what, const std::string& sql) const;
  sqlite3* db_ = nullptr;
  std::string path_;
};

class SqliteStatement {
 public:
  SqliteStatement(SqliteStatement&& other) noexcept;
  ~SqliteStatement();
  SqliteStatement(const SqliteStatement&) = delete;
  SqliteStatement& operator=(const SqliteStatement&) = delete;
  SqliteStatement& operator=(SqliteStatement&&) = delete;

  // Binds are 1-based, like SQLite's. Each returns *this for chaining.
  SqliteStatement& bind(int index, std::int64_t value);
  SqliteStatement& bind(int index, int value) { return bind(index, static_cast<std::int64_t>(value)); }
  SqliteStatement& bind(int index, double value);
  SqliteStatement& bind(int index, const std::string& text);
  SqliteStatement& bind_blob(int index, const std::string& bytes);
  SqliteStatement& bind_null(int index);
  // Binds `text`, or NULL when it is empty.
  SqliteStatement& bind_optional(int index, const std::string& text);

  // Advances to the next row; false when done.
  bool step();
  // Runs a statement that returns no rows.
  void run();

  // Reads of the current row, 0-based like SQLite's.
  std::int64_t int64(int column) const;
  double real(int column) const;
  std::string text(int column) const;
  std::string blob(int column) const;
  bool is_null(int column) const;

 private:
  friend class SqliteDb;
  SqliteStatement(SqliteDb& db, sqlite3_stmt* stmt, std::string sql);
  SqliteDb* db_;
  sqlite3_stmt* stmt_;
  std::string sql_;
};

// BEGIN IMMEDIATE on construction; ROLLBACK on destruction unless commit()
// ran, so an exception anywhere inside leaves the database as it was.
class SqliteTransaction {
 public:
  explicit SqliteTransaction(SqliteDb& db);
  ~SqliteTransaction();
  SqliteTransaction(const SqliteTransaction&) = delete;
  SqliteTransaction& operator=(const SqliteTransaction&) = delete;
  void commit();

 private:
  SqliteDb& db_;
  bool done_ = false;
};

}  // namespace toda::server
